"""The controller step on emulated Cortex-M cores, against the host's double build.

    python -m generator.bench.on_target [--r 2 3 4] [--targets m4f m7] [--states 100]
                                        [--opt -O2] [--cycles] [--split] [--work DIR]
                                        [--json FILE]

For each system (r = 2, 3, 4: dual_puma560_rod, the committed folder; triple_puma560_plate
and quad_puma560_plate, generated into the work folder) and target (``firmware.TARGETS``:
float on a Cortex-M4F, double on a Cortex-M7), it builds the firmware of runtime_c/firmware/
with a table of consistent states (``target_states``), runs it under QEMU and compares the
torques of every step with ``<prefix>_ctrl_step`` compiled for the host in double
(``runtime_binding.Controller``) on the same inputs (the float-rounded table for the float
target), the same sequence on one controller from ``ctrl_init``. It prints one line per run and
exits 1 when a run's torques, return codes, status flags or faults differ beyond the tolerance,
2 when a tool is missing or the firmware fails to build or run.

Tolerances, as a relative error over the whole table, max |τ_target − τ_host| / max |τ_host|
(``relative_error`` with floor 0, the torque scale being the largest torque of the table):

- double (M7): 1e-12. Both builds are IEEE-754 binary64 running the same C with
  ``-std=c99`` (so no contraction into fused multiply-adds on either side); only libm differs
  (newlib against glibc, each within an ulp or two of sin, cos, atan2, sqrt), and those ulps
  reach the torque amplified by the step's conditioning (below), about 1e-14 at most.
- float (M4F): 1e-3. Single precision has u = 2^-24 ≈ 6e-8. The step's error is dominated by the
  exact inverse of each arm's 6 × 6 hand Jacobian J_h (the law applies J_h^-1 through the
  generated products): a backward-stable evaluation leaves a relative error of about
  κ(J_h) · c · u, κ the 2-norm condition number and c the growth of the straight-line
  kernels (a few tens of rounded operations along the longest dependency chain of the
  kinematics, and a torque that is a sum of terms larger than itself). The runs report the
  largest κ(J_h) over the table's states (Pinocchio's hand Jacobians, independent of the
  generated code): 9 for the PUMA tables of r = 2, 3, 4, so even c = 1000 gives
  κ c u = 5e-4 < 1e-3 (at c = 100 the bound holds up to κ ≈ 170). Measured: 2.6e-6 to 3.8e-6,
  i.e. c ≈ 5-7; a host float build of the same step (gcc x86-64, SSE binary32, the same
  inputs) gives the same 2.7e-6 to 3.4e-6, a second witness that this is the arithmetic's own
  error and not the target's.

``--cycles`` also runs each firmware under ``-d in_asm,exec,nochain`` (``exec_trace``): the
executed instructions of each ctrl_step call from QEMU's own log (a check of the -icount count,
which also holds the few instructions the compiler put between the SysTick reads and the call,
0 to 11 in these builds, the same on every step) and the mix that
``cycle_model`` turns into cycles, CPI and the share of the 7 ms period at 168 MHz (M4F) and
400 MHz (M7); it prints the README's table, and the budget table (``budget``: the shares of
1 ms and 7 ms by the cycle model and by the pessimistic flash bound). ``--split`` runs the
split-mode firmware too (one board per arm, main.c's FW_SPLIT; its torques compared with the
host's ctrl_step like the single board's).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..codegen.binding import read_manifest
from ..codegen.emit import generate_system
from ..codegen.runtime_binding import Controller
from ..description.system import SystemDescription, load_system
from ..model.accuracy import relative_error
from ..reference.closed_chain import ClosedChain
from ..resources import generated_dir
from . import budget, cycle_model, exec_trace, firmware, target_states

SYSTEMS = {2: "dual_puma560_rod", 3: "triple_puma560_plate", 4: "quad_puma560_plate"}
TOLERANCE = {"float": 1e-3, "double": 1e-12}
"""Relative torque error allowed against the host double build (see the module docstring)."""
PERIOD = 0.007
"""The control period of the paper's controller (s)."""
CLOCK_HZ = {"m4f": 168e6, "m7": 400e6}
"""The clocks the estimate is for: an STM32F407-class M4F, an STM32H743-class M7."""
OFFSET_MAX = 16
"""Most instructions the -icount count may hold beyond ctrl_step itself (the argument setup,
the call and the result store the compiler puts between the two SysTick reads: 0 to 11 in
the measured builds); ``trace_cycles`` refuses a larger or a step-dependent difference."""


@dataclass
class HostRun:
    tau: np.ndarray
    rc: np.ndarray
    status: np.ndarray
    fault: np.ndarray


def generated_folder(name: str, work: Path) -> Path:
    """The dual PUMA's committed folder; the others generated into ``work/gen/<name>``."""
    if name == SYSTEMS[2]:
        return generated_dir(name)
    out = work / "gen" / name
    if not (out / "manifest.json").is_file():
        generate_system(load_system(name), out, force=True)
    return out


def host_steps(generated: Path, precision: str, table: np.ndarray) -> HostRun:
    """``ctrl_step`` compiled for the host, over the table in order from ``ctrl_init``."""
    ctrl = Controller(generated, precision=precision)
    cols = target_states.columns_for(ctrl.n, ctrl.r)
    outs = [ctrl.step(*(row[cols[k]] for k in target_states.INPUTS)) for row in table]
    return HostRun(
        tau=np.array([o["tau"] for o in outs]),
        rc=np.array([o["rc"] for o in outs]),
        status=np.array([o["status"] for o in outs]),
        fault=np.array([o["fault"] for o in outs]),
    )


def hand_conditioning(system: SystemDescription, table: np.ndarray) -> float:
    """The largest 2-norm condition number of a hand Jacobian J_h over the table's states
    (Pinocchio's world-aligned frame Jacobians)."""
    chain = ClosedChain(system)
    theta = target_states.columns(system)["theta"]
    worst = 0.0
    for row in table:
        for i in range(system.r):
            s = np.linalg.svd(chain.hand_jacobian(row[theta], i), compute_uv=False)
            worst = max(worst, float(s[0] / s[-1]))
    return worst


def compare(fw: firmware.FirmwareRun, host: HostRun, precision: str) -> dict:
    """The target's torques, return codes, flags and faults against the host's: the relative
    error over the table and whether it passes the precision's TOLERANCE."""
    error = relative_error(fw.tau, host.tau, floor=0.0)
    same_flow = bool(
        np.array_equal(fw.rc, host.rc)
        and np.array_equal(fw.status, host.status)
        and np.array_equal(fw.fault, host.fault)
    )
    return {
        "torque_scale": float(np.abs(host.tau).max()),
        "error": error,
        "tolerance": TOLERANCE[precision],
        "same_flow": same_flow,
        "flags_set": int(np.count_nonzero(host.status)),
        "ok": bool(error <= TOLERANCE[precision] and same_flow),
    }


@dataclass
class Execution:
    """One firmware run on a target and the host's run on the same table."""

    system: SystemDescription
    target: firmware.Target
    generated: Path
    prefix: str
    table: np.ndarray
    elf: Path
    fw: firmware.FirmwareRun
    host: HostRun


def execute(
    r: int,
    target_name: str,
    work: Path,
    states: int,
    seed: int,
    opt: str = "-O2",
    split: bool = False,
) -> Execution:
    """Build the firmware of system ``SYSTEMS[r]`` for the target with a seeded table of
    ``states`` rows, run it under QEMU and the host double build on the same table; ``split``:
    the split-mode firmware (one board per arm; its torques are compared with ctrl_step's)."""
    name = SYSTEMS[r]
    target = firmware.TARGETS[target_name]
    system = load_system(name)
    generated = generated_folder(name, work)
    prefix = read_manifest(generated)["prefix"]
    table = target_states.rounded(target_states.state_table(system, states, seed), target.precision)
    out_dir = work / f"{name}_{target.name}{'_split' if split else ''}"
    out_dir.mkdir(parents=True, exist_ok=True)
    header = target_states.write_header(table, prefix, target.precision, out_dir / "fw_states.h")
    elf = firmware.build(generated, target, header, out_dir, opt=opt, split=split)
    fw = firmware.run(elf, target)
    host = host_steps(generated, "double", table)
    return Execution(system, target, generated, prefix, table, elf, fw, host)


def run_one(
    r: int,
    target_name: str,
    work: Path,
    states: int,
    seed: int,
    cycles: bool,
    opt: str = "-O2",
    split: bool = False,
) -> dict:
    """``execute`` and ``compare`` one (system, target, mode), with the sizes, the stack and,
    with ``cycles``, the execution-log estimate; the result as a dictionary."""
    ex = execute(r, target_name, work, states, seed, opt, split)
    target, fw, elf = ex.target, ex.fw, ex.elf
    image = firmware.image_size(elf)
    instructions = fw.instructions()
    res = {
        "r": r,
        "system": ex.system.name,
        "target": target.name,
        "core": target.core,
        "machine": target.machine,
        "precision": target.precision,
        "mode": "split" if split else "single",
        "states": fw.states,
        **compare(fw, ex.host, target.precision),
        "instructions_mean": float(instructions.mean()),
        "instructions_max": int(instructions.max()),
        "stack_used": fw.stack["used"],
        "stack_below_main": fw.stack["below_main"],
        "controller_bytes": fw.sizes["controller"],
        "scratch_bytes": fw.sizes["scratch"],
        "io_bytes": fw.sizes["input"] + fw.sizes["output"],
        "flash_bytes": image["text"] + image["data"] - fw.sizes["table"],
        "ram_bytes": image["data"] + image["bss"] - fw.sizes["results"],
        "image": image,
    }
    if target.precision == "float" and not split:
        res["host_float_error"] = relative_error(
            host_steps(ex.generated, "float", ex.table).tau, ex.host.tau, floor=0.0
        )
        res["hand_condition_max"] = hand_conditioning(ex.system, ex.table)
    if cycles:
        res.update(trace_cycles(elf, target, elf.parent, ex.prefix, instructions, r, split))
    return res


def traced_steps(
    log: Path, sym: dict, prefix: str, r: int, split: bool, target: str
) -> list[exec_trace.Call]:
    """Per step, the traced call of ctrl_step, or in split mode the slowest board's (by the
    cycle model) board_step_measure + board_step_torque."""
    if not split:
        return exec_trace.calls(log, sym[f"{prefix}_ctrl_step"][0], sym["main"])
    caller = sym.get("split_step", sym["main"])  # main.c's, unless the compiler inlined it
    measures = exec_trace.calls(log, sym[f"{prefix}_board_step_measure"][0], caller)
    torques = exec_trace.calls(log, sym[f"{prefix}_board_step_torque"][0], caller)
    if len(measures) != len(torques) or len(measures) % r:
        raise firmware.FirmwareError(
            f"the execution log holds {len(measures)} board measures, {len(torques)} torques"
        )
    boards = [m + t for m, t in zip(measures, torques, strict=True)]
    steps = [boards[k : k + r] for k in range(0, len(boards), r)]
    return [max(b, key=lambda c: cycle_model.cycles(c, target)) for b in steps]


def fetch_figures(calls: list[exec_trace.Call]) -> dict:
    """Means over the steps of what the core fetched (``exec_trace.Call``), per line size."""
    sizes = exec_trace.LINE_BYTES
    return {
        "fetched_bytes": float(np.mean([c.fetched_bytes for c in calls])),
        "literal_loads": float(np.mean([c.literal_loads for c in calls])),
        "line_entries": {str(b): float(np.mean([c.line_entries[b] for c in calls])) for b in sizes},
        "branch_line_entries": {
            str(b): float(np.mean([c.branch_line_entries[b] for c in calls])) for b in sizes
        },
        "distinct_lines": {
            str(b): float(np.mean([c.distinct_lines(b) for c in calls])) for b in sizes
        },
    }


def trace_cycles(
    elf: Path,
    target: firmware.Target,
    out_dir: Path,
    prefix: str,
    instructions: np.ndarray,
    r: int = 2,
    split: bool = False,
) -> dict:
    """Instructions, estimated cycles and fetches per step from QEMU's execution log."""
    log = out_dir / "exec.log"
    cmd = firmware.qemu_command(
        elf, target, out_dir / "trace.console.txt", ("-d", "in_asm,exec,nochain", "-D", str(log))
    )
    firmware.run_command(cmd, target)
    sym = exec_trace.symbols(elf)
    calls = traced_steps(log, sym, prefix, r, split, target.name)
    log.unlink()
    counted = np.array([c.instructions for c in calls])
    if counted.shape != instructions.shape:
        raise firmware.FirmwareError(f"the execution log holds {len(calls)} traced steps")
    offset = instructions - counted
    # one offset for every step, give or take the readings' rounding to whole ticks (split
    # mode: two calls a board, two offsets and two roundings)
    calls_per_step = 2 if split else 1
    if (
        offset.min() < -calls_per_step
        or offset.max() > calls_per_step * OFFSET_MAX
        or np.ptp(offset) > calls_per_step
    ):
        raise firmware.FirmwareError(
            f"-icount and the execution log disagree: offsets {sorted(set(offset.tolist()))}"
        )
    cyc = np.array([cycle_model.cycles(c, target.name) for c in calls])
    mean_cycles = float(cyc.mean())
    return {
        **fetch_figures(calls),
        "trace_instructions_mean": float(counted.mean()),
        "icount_minus_trace": sorted({int(d) for d in instructions - counted}),
        "cycles_mean": mean_cycles,
        "cpi": cycle_model.cpi(calls, target.name),
        "period_share": mean_cycles / CLOCK_HZ[target.name] / PERIOD,
        "clock_hz": CLOCK_HZ[target.name],
        "mix": cycle_model.mix(calls),
    }


def budget_runs(work: Path, rs=(2,), states: int = 100, seed: int = 0) -> list[dict]:
    """``run_one`` with the execution log for every r, part of ``budget.PARTS`` and mode (single
    board, one board per arm); the budget's rows (``budget.rows``). FirmwareError when a tool
    is missing or a run differs from the host's."""
    firmware.require_tools()
    results = [
        run_one(r, target, work, states, seed, cycles=True, split=split)
        for r in rs
        for split in (False, True)
        for target in budget.PARTS
    ]
    if not all(res["ok"] for res in results):
        raise firmware.FirmwareError("the step on the target differs from the host's")
    return budget.rows(results)


def summary_line(res: dict) -> str:
    verdict = "OK  " if res["ok"] else "FAIL"
    mode = " split" if res.get("mode") == "split" else ""
    line = (
        f"{verdict} r={res['r']} {res['target']}{mode} ({res['core']} {res['precision']}, "
        f"{res['machine']}): {res['states']} steps, torque error {res['error']:.2e} of "
        f"{res['torque_scale']:.1f} N m (tolerance {res['tolerance']:.0e}), "
        f"flags/faults {'same' if res['same_flow'] else 'DIFFER'}; "
        f"{res['instructions_mean']:.0f} instructions/step; stack {res['stack_used']} B; "
        f"controller {res['controller_bytes']} B + scratch {res['scratch_bytes']} B; "
        f"flash {res['flash_bytes']} B"
    )
    if "host_float_error" in res:
        line += (
            f"; host float build error {res['host_float_error']:.2e}, "
            f"max cond(J_h) {res['hand_condition_max']:.0f}"
        )
    if "cycles_mean" in res:
        line += (
            f"; CPI {res['cpi']:.2f}, {res['cycles_mean']:.0f} cycles = "
            f"{100 * res['period_share']:.2f} % of {PERIOD * 1e3:g} ms at "
            f"{res['clock_hz'] / 1e6:.0f} MHz"
        )
    return line


def markdown_table(results: list[dict]) -> str:
    """The README's table: one row per r, the M4F and M7 columns side by side."""
    rows = [
        "| r | core | instructions / step | CPI | cycles / step | % of 7 ms | stack | "
        "controller RAM | scratch | flash |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    single = [res for res in results if res.get("mode", "single") == "single"]
    for res in sorted(single, key=lambda x: (x["r"], x["target"])):
        cyc = res.get("cycles_mean")
        rows.append(
            f"| {res['r']} | {res['core']} {res['precision']} @ "
            f"{CLOCK_HZ[res['target']] / 1e6:.0f} MHz | "
            f"{res.get('trace_instructions_mean', res['instructions_mean']):,.0f} | "
            + (
                f"{res['cpi']:.2f} | {cyc:,.0f} | {100 * res['period_share']:.2f} % | "
                if cyc
                else "– | – | – | "
            )
            + f"{res['stack_used']:,} B | {res['controller_bytes']:,} B | "
            f"{res['scratch_bytes']:,} B | {res['flash_bytes']:,} B |"
        )
    return "\n".join(rows).replace(",", " ")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m generator.bench.on_target")
    parser.add_argument("--r", type=int, nargs="+", choices=sorted(SYSTEMS), default=[2])
    parser.add_argument("--targets", nargs="+", choices=sorted(firmware.TARGETS),
                        default=["m4f", "m7"])  # fmt: skip
    parser.add_argument("--states", type=int, default=100, help="table rows (>= 1)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--opt", choices=["-O2", "-O3", "-Os"], default="-O2",
                        help="optimisation of the firmware build")  # fmt: skip
    parser.add_argument("--cycles", action="store_true", help="execution-log cycle estimate")
    parser.add_argument("--split", action="store_true", help="also one board per arm")
    parser.add_argument("--work", type=Path, help="build folder (default: a temporary one)")
    parser.add_argument("--json", type=Path, help="write the results here")
    args = parser.parse_args(argv)
    if args.states < 1:
        parser.error("--states must be >= 1")
    try:
        firmware.require_tools()
        with tempfile.TemporaryDirectory(prefix="multiarm-target-") as tmp:
            work = args.work or Path(tmp)
            results = []
            for r in args.r:
                for split in (False, True) if args.split else (False,):
                    for t in args.targets:
                        one = run_one(
                            r, t, work, args.states, args.seed, args.cycles, args.opt, split
                        )
                        results.append(one)
                        print(summary_line(results[-1]), flush=True)
    except firmware.FirmwareError as exc:
        print(f"on_target: error: {exc}", file=sys.stderr)
        return 2
    if args.cycles:
        print(markdown_table(results))
        print(budget.table(budget.rows(results)))
    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n", encoding="utf-8")
    return 0 if all(res["ok"] for res in results) else 1


if __name__ == "__main__":
    sys.exit(main())
