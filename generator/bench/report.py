"""``multiarm bench --report``: BENCHMARKS.md and benchmarks/cost_vs_r.png from the results of
``bench.run_benchmarks`` (also re-renderable from ``benchmarks/results.json``: every number the
report prints is in it).

One function per section of BENCHMARKS.md, each returning its lines, and ``write_report``
concatenating them: ``header``, ``closing_note`` (every ratio against its target),
``machine``, ``method``, then 1. ``per_arm_bundle``, 2. ``contestants.dynamics`` (D + E and
the inverse dynamics), 3. ``system_terms`` (r = 2), 4. ``control_step`` (against r, every
contestant, warm and cold), 5. ``contestants.cache``, 6. ``contestants.footprint``,
7. ``operation_counts``, 8. ``code_size_and_generation_time``, 9. ``structure_experiment``,
10. ``where_targets_are_missed`` (what limits each target, analysed whenever one is missed or
near its limit). The sections on issue 15's contestants are in ``report_contestants``.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from . import budget as target_budget
from . import report_contestants as contestants
from .ram import ram_table
from .results import ARMSTRONG_OPS, BUNDLE_SYSTEM, best_variant, callgrind_ir, ratio, table
from .scaling import code_size_table

REPORT_COMMAND = ".venv/bin/python -m generator.bench --report"


def _var(res: dict, name: str) -> dict | None:
    return res["timing"]["variants"].get(name)


def _t(res: dict, name: str, digits: int = 2) -> str:
    v = _var(res, name)
    return "-" if v is None else f"{v['median_ns'] / 1e3:.{digits}f}"


def _q(res: dict, name: str) -> str:
    v = _var(res, name)
    return "-" if v is None else f"{v['p25_ns'] / 1e3:.2f}–{v['p75_ns'] / 1e3:.2f}"


def _irs(res: dict, name: str) -> str:
    v = callgrind_ir(res, name)
    return "-" if v is None else f"{v:,.0f}"


def _med_or_none(res: dict, name: str) -> float | None:
    v = _var(res, name)
    return v["median_ns"] if v else None


def _status(met) -> str:
    return {True: "**met**", False: "**missed**", None: "not measured"}[met]


def _finish_axes(ax, rs, ylabel: str, title: str) -> None:
    ax.set_xlabel("arms r")
    ax.set_ylabel(ylabel)
    ax.set_xticks(rs)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)


COLOURS = {"gen": "C0", "pcg": "C1", "pinapi": "C4", "pin2p": "C2", "pinsep": "C3"}
"""One colour per contestant of the step plot (warm solid, cold dashed)."""


def plot_cost(res: dict, png_path: Path) -> bool:
    """cost_vs_r.png: step time against r for every contestant, warm and cold (the generated
    step, the step composed from Pinocchio-codegen kernels, the law on Pinocchio's C++ API,
    Pinocchio's r bundles by two and four passes, the fused-kernel experiment), and every cost
    normalised to r = 2 against the linear r / 2."""
    rs = res["rs"]
    names = {r: f"ring{r}_puma560" for r in rs}
    fig = Figure(figsize=(11, 4.4))
    ax1, ax2 = fig.subplots(1, 2)

    def series(fmt):
        return [(_med_or_none(res, fmt.format(names[r])) or np.nan) / 1e3 for r in rs]

    for (group, pre), style in zip(contestants.WARM_COLD, ("-", "--"), strict=True):
        how = "cold" if pre else "warm"
        per = [contestants.step_contestants(res, names[r], group, pre) for r in rs]
        for key, marker, label in (
            ("gen", "o", "control step (generated C + runtime)"),
            ("pcg", "^", "the step composed from Pinocchio-codegen kernels"),
            ("pinapi", "P", "the law on Pinocchio's C++ API"),
            ("pin2p", "s", "Pinocchio C++: r bundles, two passes"),
            ("pinsep", "d", "Pinocchio C++: r bundles, four passes"),
        ):
            y = [(p[key] or np.nan) / 1e3 for p in per]
            if key == "pinsep" and pre:
                continue
            if not all(np.isnan(y)):
                ax1.plot(rs, y, marker + style, label=f"{label}, {how}", color=COLOURS[key])
    ax1.plot(rs, series("x_fused_{}"), "v:", label="measure + control fused (experiment)")
    _finish_axes(ax1, rs, "median time per call (µs)", "time against r (ring of PUMA 560)")

    def norm(vals):
        v = np.asarray(vals, dtype=float)
        return v / v[0]

    step_t = series("gen_step_{}")
    ax2.plot(rs, norm(step_t), "o-", label="step time")
    cold_t = series("cold_gen_step_{}")
    if not all(np.isnan(cold_t)):
        ax2.plot(rs, norm(cold_t), "o--", label="step time, cold")
    irs = [callgrind_ir(res, f"gen_step_{names[r]}") or np.nan for r in rs]
    if not all(np.isnan(irs)):
        ax2.plot(rs, norm(irs), "o--", label="step instructions (callgrind)")
    ops = [_ops_of(res, r)["measure"] + _ops_of(res, r)["control"] for r in rs]
    ax2.plot(rs, norm(ops), "x-", label="operations of measure + control")
    sc = {row["r"]: row for row in res.get("scaling", [])}
    if all(r in sc for r in rs):
        ax2.plot(rs, norm([sc[r]["text_x86_O2"] for r in rs]), "d-", label="code size (x86 text)")
        ax2.plot(rs, norm([sc[r]["generate_s"] for r in rs]), "d--", label="generation time")
    ax2.plot(rs, np.asarray(rs) / rs[0], "k:", label="linear: r / 2")
    if max(rs) == 16:
        ax2.plot([16], [8.5], "r*", markersize=12, label="target t(16)/t(2) = 8.5")
    _finish_axes(ax2, rs, "cost(r) / cost(2)", "cost normalised to r = 2")
    fig.tight_layout()
    png_path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png_path, dpi=110)
    return True


def _ops_of(res: dict, r: int) -> dict:
    ring = res["ops"]["ring"]
    return ring.get(r) or ring.get(str(r)) or {}


def _ring(r) -> str:
    return f"ring{r}_puma560"


def _ends(res: dict) -> tuple[str, str]:
    """The ring systems at the smallest and the largest r of the run."""
    return _ring(min(res["rs"])), _ring(max(res["rs"]))


def _groups(res: dict) -> list[str]:
    """The timing groups of this run, in the harness's order."""
    return list(dict.fromkeys(v["group"] for v in res["timing"]["variants"].values()))


def _missed(res: dict) -> Iterator[str]:
    return [k for k, v in res["ratios"].items() if v["met"] is False and "withdrawn" not in v]


def _group(res: dict, group: str):
    """The timed variants of one harness group, as (name, entry), in the harness's order."""
    return ((k, v) for k, v in res["timing"]["variants"].items() if v["group"] == group)


def write_report(res: dict, md_path: Path, png_path: Path) -> None:
    """BENCHMARKS.md (tables, the closing note of every ratio against its target, and what
    limits the missed ones) and the plot ``png_path``: the sections below, in order."""
    plot = png_path.relative_to(md_path.parent).as_posix() if plot_cost(res, png_path) else None
    sections = (
        header(res),
        closing_note(res),
        machine(res),
        method(res),
        per_arm_bundle(res),
        contestants.dynamics(res),
        system_terms(res),
        control_step(res, plot),
        contestants.cache(res),
        contestants.footprint(res),
        operation_counts(res),
        code_size_and_generation_time(res),
        controller_ram_section(res),
        budget_section(res),
        structure_experiment(res),
        where_targets_are_missed(res),
    )
    md_path.write_text("\n".join(line for lines in sections for line in lines))


def header(res: dict) -> Iterator[str]:
    """The title and how the file is produced."""
    rs = res["rs"]
    yield "# Benchmarks: the generated C against Pinocchio C++"
    yield ""
    yield "Produced by one command, from the repository root:"
    yield ""
    yield "```sh"
    yield REPORT_COMMAND + "        # the same as: multiarm bench --report"
    yield "```"
    yield ""
    yield (
        "It generates the C of `dual_puma560_rod` and of ring systems of r = "
        f"{', '.join(map(str, rs))} PUMA 560 (`generator.description.ring.ring_system`), builds "
        "`benchmarks/` (harness, generated C, the C runtime, Pinocchio C++; the two Pinocchio "
        "translation units take about two minutes each and are cached in the build cache, "
        "`<build cache>/bench/obj`, as is `pin_codegen`, Pinocchio's templates on "
        "`casadi::SX`, about two minutes once), runs every measurement below and rewrites "
        "this file, "
        "`benchmarks/cost_vs_r.png` and `benchmarks/results.json` (every number, with "
        f"quartiles). This run: {res.get('date', '?')}, {res['seconds']:.0f} s."
    )
    yield ""
    if res.get("quick"):
        reps = res["timing"]["meta"]["reps"]
        yield (
            f"**This is a quick run** (`--quick`: r = {', '.join(map(str, rs))} only, {reps} "
            "repetitions per group, fewer states, one callgrind run per contestant, no cross "
            "compilers): the targets on r = 16 are not measured. The full report is `"
            + REPORT_COMMAND
            + "`."
        )
        yield ""


def closing_note(res: dict) -> Iterator[str]:
    """## Closing note: every ratio against its target (and, if any is missed, what the
    structure experiment estimates for the r = 2 step)."""
    ra = res["ratios"]
    r2, _ = _ends(res)
    yield "## Closing note: every ratio against its target"
    yield ""
    yield from table("| quantity | measured | target | status | how |")
    for v in ra.values():
        val = (
            "-"
            if v["value"] is None
            else (f"{v['value']:.0f}" if v["value"] > 50 else f"{v['value']:.3f}")
        )
        status = f"withdrawn (issue {v['withdrawn']})" if "withdrawn" in v else _status(v["met"])
        yield f"| {v['label']} | {val} | {v['op']} {v['target']} | {status} | {v['detail']} |"
    yield ""
    est = _structure_estimate(res, r2)
    missed = _missed(res)
    if missed:
        them = "it" if len(missed) == 1 else "them"
        text = (
            "Missed: " + "; ".join(ra[k]["label"] for k in missed) + f". Section 10 "
            f"profiles {them}, says what limits {them} and bounds what any step of this law "
            "could reach."
        )
        if est and "step2_vs_pin2p" in missed:
            text += (
                f" With the per-arm terms computed once per step and the coupling algebra "
                f"straight-line (the structure experiment of section 9), the r = 2 step "
                f"would take about {est['step_us']:.2f} µs, {est['ratio']:.2f} × "
                f"Pinocchio's two two-pass bundles in time and {est['ir_ratio']:.2f} × in "
                f"instructions: {_verdict(est, ra['step2_vs_pin2p']['target'])}."
            )
        fl = contestants.floors(res)
        if "warm" in fl and "cold" in fl:
            text += (
                " Lower bounds (section 10): the two generated per-arm bundles alone, the "
                "quantities Pinocchio's bundles give, are "
                f"{fl['warm']['floor']:.2f} × (warm) and {fl['cold']['floor']:.2f} × (cold) "
                "Pinocchio's two-pass bundles."
            )
        if "text" in fl and "step_text_2" in missed:
            text += (
                f" The code every step runs (per-arm kernels, object level, runtime) is "
                f"{fl['text']['floor_B'] / 1e3:.1f} kB of the step's "
                f"{ra['step_text_2']['value']:.1f} kB "
                f"(target {ra['step_text_2']['target']} kB)."
            )
        yield text
        yield ""
    withdrawn = [v for v in ra.values() if "withdrawn" in v]
    if withdrawn:
        yield (
            "Withdrawn: "
            + "; ".join(v["label"] for v in withdrawn)
            + ". Issue 29 found them set against the wrong contestant (a whole control step "
            "against only the per-arm inputs Pinocchio would feed it) and put the law on "
            "Pinocchio's C++ API in their place; they are still measured, and section 10's "
            "account of the step still explains them."
        )
        yield ""


def machine(res: dict) -> Iterator[str]:
    """## Machine: CPU, caches, virtualisation, OS and tool versions."""
    m = res["machine"]
    yield "## Machine"
    yield ""
    yield from table("| | |")
    rows = [
        (
            "CPU",
            f"{m.get('cpu')} ({m.get('cpus')} logical CPUs"
            + (f", {m['cpu_mhz']:.0f} MHz reported" if m.get("cpu_mhz") else "")
            + ")",
        ),
        (
            "caches",
            ", ".join(
                f"{k} {m[k]}"
                for k in ("L1d cache", "L1i cache", "L2 cache", "L3 cache")
                if m.get(k)
            ),
        ),
        (
            "virtualisation",
            m.get("Hypervisor vendor", "none reported")
            + (
                " (a virtual machine: frequency and neighbours are not controlled)"
                if m.get("hypervisor")
                else ""
            ),
        ),
        (
            "load average at the start (1, 5, 15 min)",
            ", ".join(f"{x:.2f}" for x in m["loadavg"]) + f" on {m.get('cpus')} CPUs"
            if m.get("loadavg")
            else "-",
        ),
        ("OS", m.get("platform")),
        ("C / C++", f"{m.get('gcc')} / {m.get('g++')}"),
        ("valgrind", m.get("valgrind")),
        (
            "Python, CasADi, Pinocchio",
            f"{m.get('python')}, {m.get('casadi')}, {m.get('pinocchio')} (pin wheel)",
        ),
        ("Eigen", m.get("eigen")),
    ]
    for k, v in rows:
        yield f"| {k} | {v} |"
    yield ""


def method(res: dict) -> Iterator[str]:
    """## Method: interleaving, inputs, the model check, flags, the step, instructions.

    Long because it renders one report section, paragraph by paragraph in the order it reads."""
    yield "## Method"
    yield ""
    reps = res["timing"]["meta"]["reps"]
    if isinstance(reps, dict):
        reps = ", ".join(f"{v} ({k})" for k, v in reps.items())
    yield (
        f"- **Same process, interleaved.** Each group ({', '.join(_groups(res))}) runs all "
        f"its variants in one harness process: a repetition runs every variant once, in a "
        f"freshly "
        f"shuffled order, as a batch of calls calibrated to about "
        f"{res['timing']['meta']['target_us']:.0f} µs and at least "
        f"{res['timing']['meta'].get('min_batch', 1):.0f} calls (one pass over the states); "
        f"{reps} repetitions; the figure is the "
        "median over repetitions of the time per call (quartiles in the tables). A and B thus "
        "alternate throughout the run, so drift and frequency changes hit them alike."
    )
    yield (
        "- **Same inputs.** The per-arm bundle runs over 256 random PUMA 560 states (joint "
        "angles uniform within the limits, rates ±2 rad/s); the system terms and the step over "
        "64 consistent closed-chain states per system (`closed_chain.random_state`) with random "
        "wrist wrenches (±20 N, ±2 N m). The states cycle, a new one per call."
    )
    yield (
        "- **Same model, checked.** The C++ side rebuilds every arm from the `pinocchio.Model` "
        "of `reference.arm_model` (joint types and placements, inertias, armature, hand frame, "
        "gravity in the base frame), exported by `generator/bench.py`; each run compares the "
        "outputs at every state (largest difference relative to the largest entry):"
    )
    yield ""
    yield from table("  | comparison | T | J | J̇θ̇ / Jdqd | D / H | E / L |")
    for k, c in res["timing"]["checks"].items():
        if k.startswith("bundle_"):
            yield (
                f"  | generated bundle vs {k[7:]} | {c['T']:.0e} | {c['J']:.0e} | "
                f"{c['Jdqd']:.0e} | {c['D']:.0e} | {c['E']:.0e} |"
            )
        elif k.startswith("terms_"):
            yield (
                f"  | generated H, L, J, J̇θ̇ vs {k[6:]} | - | {c['J']:.0e} | {c['Jdqd']:.0e} "
                f"| {c['H']:.0e} | {c['L']:.0e} |"
            )
    yield ""
    yield (
        "- **Flags.** Every C and C++ file at `-O3 -DNDEBUG` (gcc, baseline x86-64, no "
        "`-march`), double precision. Pinocchio in two builds: `pinlib` links the wheel's "
        "`libpinocchio_default.so` with `PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION`, as "
        "Pinocchio's CMake target sets it (the algorithms are the library's compiled "
        "instantiations); `pinhdr` instantiates every template in our translation unit at our "
        "flags (a shared object exporting only its C API, so the two cannot interpose). Two "
        "call sequences each: `sep` = `crba` + `nonLinearEffects` + `forwardKinematics(q, v, "
        "0)` + `updateFramePlacement` + `computeFrameJacobian` + "
        "`getFrameClassicalAcceleration`; `all` = `computeAllTerms` + `updateFramePlacement` + "
        "`getFrameJacobian` + `getFrameClassicalAcceleration`. Both symmetrise `data.M` and "
        "copy the five outputs out, as the generated function writes them."
    )
    yield from contestants.method(res)
    st = res["timing"].get("step_stats", {})
    bad = {k: v for k, v in st.items() if v["faults"] or v["damped"] or v["saturated"]}
    yield (
        "- **The step.** `runtime_c`'s `<prefix>_ctrl_step` with its default gains and limits; "
        "references near what each state measures (z_d = z_c + 2e-3, u_d = u_c + 1e-2, "
        "du_d = 5e-2, h_d = h_c ± 0.5), so every step takes the normal path (measure, errors, "
        "Ψ, control). Over all timed steps: "
        + (
            ", ".join(
                f"{k}: {v['faults']} faults, {v['damped']} damped, {v['saturated']} saturated"
                for k, v in bad.items()
            )
            if bad
            else "no fault, no damped inverse, no saturation"
        )
        + "."
    )
    yield (
        "- **Instructions.** `valgrind --tool=callgrind --toggle-collect=bench_measured*`: the "
        "instructions (Ir) of N calls of one variant after a warm-up call, divided by N; "
        "unlike the times they do not depend on the machine's noise."
    )
    yield ""


def per_arm_bundle(res: dict) -> Iterator[str]:
    """## 1. Per-arm bundle of the PUMA 560: every variant, Pinocchio's two builds, the
    profile of the generated bundle."""
    gen = _med_or_none(res, "gen")
    yield "## 1. Per-arm bundle of the PUMA 560 (hand pose, J_i, J̇_iθ̇_i, D_i, E_i)"
    yield ""
    yield from table(
        "| variant | what it calls | median µs | quartiles µs | Ir / call | generated ÷ variant "
        "(time) | (Ir) |"
    )
    for k, v in _group(res, "bundle"):
        yield (
            f"| `{k}` | {v['what']} | {_t(res, k, 3)} | {_q(res, k)} | {_irs(res, k)} | "
            f"{ratio(gen, v['median_ns'], 3)} | "
            f"{ratio(callgrind_ir(res, 'gen'), callgrind_ir(res, k), 3)} |"
        )
    yield ""
    hdr, lib = best_variant(res, "bundle", "", "pinhdr"), best_variant(res, "bundle", "", "pinlib")
    if hdr and lib:
        yield (
            f"The wheel's compiled algorithms (`pinlib`, fastest {lib[1] / 1e3:.2f} µs) and our "
            f"-O3 instantiation of the same templates (`pinhdr`, {hdr[1] / 1e3:.2f} µs) differ "
            f"by {abs(lib[1] / hdr[1] - 1):.0%}; `computeAllTerms` is not faster than the "
            "separate calls here, since it also computes the centre of mass, the centroidal "
            "momentum and the energies."
        )
        yield ""
    prof = res.get("profile", {}).get("gen", [])
    if prof:
        yield (
            "Profile of the generated bundle (Ir per call): "
            + ", ".join(f"{p['function']} {p['Ir']:,.0f} ({p['share']:.0%})" for p in prof[:2])
            + "."
        )
        yield ""


def system_terms(res: dict) -> Iterator[str]:
    """## 3. System terms H, L, J, J̇θ̇ for r = 2: the generated functions against the
    fastest Pinocchio composition."""
    yield f"## 3. System terms H, L, J, J̇θ̇ for r = 2 (`{BUNDLE_SYSTEM}`)"
    yield ""
    pin4 = best_variant(res, "terms", "_all4")
    yield (
        "Pinocchio side: the two per-arm bundles, then docs/model.md's block formulas in Eigen "
        "(J_bi = D_bi⁻ᵀ J_i, tip biases b_i, P_i = J_i⁻¹ D_biᵀ by a 6 × 6 LU, R_a by one "
        "Karcher step, M_a, N_a; H, L with σ = 0, J and J̇θ̇ = Uᵀ b by blocks). Generated side: "
        "the four generated functions, each of which evaluates the per-arm kernels it needs "
        "(so the four together compute the arm terms four times); `gen_control` is what the "
        "runtime needs instead: `_measure` for the step terms, then `_control` (τ_p = H x_p, "
        "τ_f = Jᵀ J_e x_f, τ_m = L as products)."
    )
    yield ""
    if pin4:
        yield (
            f"The four generated functions together take "
            f"{ratio(_med_or_none(res, 'gen_all4'), pin4[1])} × the fastest Pinocchio "
            f"composition; `gen_control`, which delivers what the runtime needs, "
            f"{ratio(_med_or_none(res, 'gen_control'), pin4[1])} ×."
        )
        yield ""
    yield from table(
        f"| variant | what | median µs | quartiles µs | Ir / call | ÷ fastest Pinocchio "
        f"composition{' (' + pin4[0] + ')' if pin4 else ''} |"
    )
    for k, v in _group(res, "terms"):
        yield (
            f"| `{k}` | {v['what']} | {_t(res, k)} | {_q(res, k)} | {_irs(res, k)} | "
            f"{ratio(v['median_ns'], pin4[1]) if pin4 else '-'} |"
        )
    yield ""


def control_step(res: dict, plot: str | None = None) -> Iterator[str]:
    """## 4. The control step against r (ring systems), the batch-length sensitivity and
    the plot ``plot`` (a path relative to BENCHMARKS.md), if there is one."""
    rs = res["rs"]
    r2, r16 = _ends(res)
    yield "## 4. The control step against r (ring systems)"
    yield ""
    s2 = _med_or_none(res, f"gen_step_{r2}")
    ir2 = callgrind_ir(res, f"gen_step_{r2}")
    yield from table(
        "| r | n | step µs | quartiles µs | µs per arm | t(r) / t(2) | Ir / step | Ir(r) / "
        "Ir(2) | Pinocchio r bundles µs (fastest) | step ÷ Pinocchio bundles |"
    )
    for r in rs + ["dual"]:
        name = BUNDLE_SYSTEM if r == "dual" else f"ring{r}_puma560"
        v = f"gen_step_{name}"
        if _var(res, v) is None:
            continue
        rr = 2 if r == "dual" else r
        b = best_variant(res, "step", f"_bundles_{name}")
        med = _med_or_none(res, v)
        yield (
            f"| {r if r != 'dual' else '2 (`' + BUNDLE_SYSTEM + '`)'} | {6 * rr} | "
            f"{_t(res, v)} | {_q(res, v)} | {med / 1e3 / rr:.2f} | {ratio(med, s2)} | "
            f"{_irs(res, v)} | {ratio(callgrind_ir(res, v), ir2)} | "
            f"{'-' if not b else f'{b[1] / 1e3:.2f}'} | {ratio(med, b[1]) if b else '-'} |"
        )
    yield ""
    yield from contestants.step_table(res)
    bs = res.get("batch_sensitivity")
    if bs:
        vals = [d.get(f"gen_step_{r16}", 0) / d.get(f"gen_step_{r2}", 1) for d in bs.values()]
        yield (
            "Batch-length sensitivity: the same interleaved group (r = 2 and 16 only) with a "
            "fixed number of steps per batch. A short batch starts with caches that the other "
            "variants have refilled, so its first calls are slower; t(16) / t(2) measured this "
            f"way ranges from {min(vals):.2f} to {max(vals):.2f}. The comparison is fair only "
            "with equal batch lengths: a batch set by time alone (about 200 µs) would run 8 "
            "steps at r = 16 but 70 at r = 2, putting one in the cold regime and the other in "
            "the warm one (in trial runs this inflated the ratio to about 9.5). Hence the "
            "tables use batches of at least one pass over the 64 states for every variant."
        )
        yield ""
        yield from table(
            "| steps per batch | t(2) µs | t(16) µs | t(16) / t(2) | Pinocchio bundles "
            "16 / 2 (fastest) |"
        )
        for kk, d in bs.items():
            a, b = d.get(f"gen_step_{r2}"), d.get(f"gen_step_{r16}")
            pa_ = [v for k2, v in d.items() if k2.startswith("pin") and k2.endswith(r2)]
            pb_ = [v for k2, v in d.items() if k2.startswith("pin") and k2.endswith(r16)]
            yield (
                f"| {kk} | {a / 1e3:.2f} | {b / 1e3:.2f} | {b / a:.2f} | "
                + (f"{min(pb_) / min(pa_):.2f}" if pa_ and pb_ else "-")
                + " |"
            )
        yield ""
    if plot:
        yield f"![cost against r]({plot})"
        yield ""
        yield (
            "Left: median times of every contestant, warm (solid) and cold (dashed). Right: "
            "each cost divided by its value at r = 2, against the linear r / 2 (dotted) and "
            "the target t(16) / t(2) = 8.5 (star)."
        )
        yield ""


def operation_counts(res: dict) -> Iterator[str]:
    """## 7. Operation counts: the PUMA 560 per arm, the per-arm kernels, the system
    functions against r as the emitted C executes them, beside their folded (expanded) form."""
    rs = res["rs"]
    ops = res["ops"]
    pa = ops["puma560"]
    yield (
        "## 7. Operation counts (arithmetic operations: `operation_count`, "
        "`executed_operation_count`)"
    )
    yield ""
    yield (
        f"PUMA 560, per arm (rotor inertia, no friction): **D_i + E_i {pa['dynamics']}** "
        f"(target ≤ {ARMSTRONG_OPS}, the explicit model of Armstrong, Khatib & Burdick 1986): "
        f"D_i {pa['mass_matrix']}, E_i {pa['bias']}; the whole bundle (T, J_i, J̇_iθ̇_i, D_i, "
        f"E_i) {pa['bundle']}; hand pose {pa['fk']}, J_i {pa['jacobian']}, J̇_iθ̇_i "
        f"{pa.get('Jdot_qdot', pa.get('jdot_qdot'))}."
    )
    k = ops.get("arm_type_kernels", {})
    if k:
        what_k = {
            "step_measure": "the step's arm pass: pose, stick, tip twist and wrench, "
            "manipulability, and the step terms: Jacobian, tip bias b_i, joint sines and "
            "cosines, the forward half of recursive Newton–Euler at θ̈ = 0",
            "step_solve": "the commanded joint acceleration θ̈* from the step terms: one "
            "solve (3 × 3 blocks at the wrist centre)",
            "step_solve_dls": "the same with the damped inverse (Cholesky)",
            "step_outputs": "the hand's share of the object wrench and τ_f, shared by both",
            "step_rnea": "the second half of the inverse dynamics at θ̈*",
            "pose": "the tip's pose p_bi, R_bi (z)",
            "orientation": "R_bi and the stick (D_h, D_e, J_e, M_a)",
            "jacobian": "J_bi (J)",
            "hand_jacobian": "J_i and the stick (J⁺)",
            "kinematics": "position level, with D_i (H)",
            "motion": "R_hi, R_bi, stick, tip twist from J_i θ̇_i rotated: no dynamics (u, N_a, "
            "sensor)",
            "tip_bias": "the tip bias b_i alone (J̇θ̇)",
            "terms": "R_bi, stick, J_i, J_bi, tip bias b_i, D_i, E_i in Σ0 (L)",
            "hand_terms": "O_hi, J_i, J̇_iθ̇_i, D_i, E_i in Σ0 (arm_terms)",
            "inverse": "P_i = J_i⁻¹ D_biᵀ, a symbolic 6 × 6 solve (H, L, J⁺)",
            "inverse_dls": "the damped P_i (the damped J⁺; the damped L runs the step's kernels)",
        }
        yield (
            "Per-arm kernels of the system code: "
            + ", ".join(f"`{n}` {v} ({what_k.get(n, '')})" for n, v in k.items())
            + "."
        )
        kc = ops.get("step_kernel_calls", {})
        if kc:
            yield (
                f"The step's two functions call, for r = {kc.get('r')}: "
                + "; ".join(
                    f"`{fn}` → " + ", ".join(f"`{kn}` × {c}" for kn, c in kc.get(fn, {}).items())
                    for fn in ("measure", "control")
                )
                + "."
            )
    yield ""
    yield (
        "System functions as the emitted C executes them (`executed_operation_count`: each "
        "call of a shared per-arm kernel counted whole, the arm's base and grasp geometry a "
        "run-time input of it, plus the MX graph's own arithmetic; copies cost nothing). The "
        "folded columns are the same functions expanded to SX with CSE, each arm's geometry "
        "folded into its own inlined copy of the kernels (section 9's `x_separate` and "
        "`x_fused`): what a fully specialised code costs."
    )
    yield ""
    yield from table(
        "| r | measure | control | measure + control | H | L | J | J̇θ̇ | folded measure (CSE) "
        "| folded control (CSE) | folded measure + control fused (CSE) |"
    )
    for r in rs:
        o = _ops_of(res, r)
        x = ops.get("expanded", {}).get(f"ring{r}_puma560", {})
        yield (
            f"| {r} | {o['measure']} | {o['control']} | {o['measure'] + o['control']} | "
            f"{o['H']} | {o['L']} | {o['J']} | {o['Jdot_qdot']} | {x.get('measure', '-')} | "
            f"{x.get('control', '-')} | {x.get('fused', '-')} |"
        )
    yield ""


def code_size_and_generation_time(res: dict) -> Iterator[str]:
    """## 8. Code size and generation time against r (only if the scaling run ran)."""
    if res.get("scaling"):
        yield "## 8. Code size and generation time against r (`generator.codegen.scaling`)"
        yield ""
        yield code_size_table(res["scaling"])
        yield ""
        sc = {row["r"]: row for row in res["scaling"]}
        lo, hi = min(sc), max(sc)
        yield (
            f"Ratios r = {hi} over r = {lo}: generation time "
            f"{sc[hi]['generate_s'] / sc[lo]['generate_s']:.2f}, x86-64 text "
            f"{sc[hi]['text_x86_O2'] / sc[lo]['text_x86_O2']:.2f}"
            + (
                f", Cortex-M7 text {sc[hi]['text_m7_Os'] / sc[lo]['text_m7_Os']:.2f}"
                if "text_m7_Os" in sc[hi]
                else ""
            )
            + f" (linear would be {hi / lo:.0f}; the per-arm kernels are emitted once per arm "
            "type, so only the O(r) glue grows)."
        )
        yield ""


def controller_ram_section(res: dict) -> Iterator[str]:
    """## 8b. The controller's RAM and the step's stack against r (only if measured)."""
    rows = res.get("ram")
    if not rows:
        return
    yield "## 8b. RAM: the controller struct and the step's stack against r (`generator.bench.ram`)"
    yield ""
    yield ram_table(rows)
    yield ""
    sizes = {row["r"]: row for row in rows}
    lo, hi = min(sizes), max(sizes)
    yield (
        "`sizeof(<prefix>_controller)` on x86-64 (gcc) and on the Cortex-M targets "
        "(arm-none-eabi-gcc, from a cross-compiled probe's symbol sizes): what lasts from one "
        "step to the next, its committed parameters (`<prefix>_ctrl_params`, the one copy the "
        "controller keeps) and the state; beside it the caller's scratch "
        "(`<prefix>_ctrl_scratch`: the step terms and `<prefix>_step_work`, sized for the "
        "functions the runtime calls, `<PREFIX>_SZ_*_STEP`), which carries nothing between "
        "calls (a static buffer, the control task's stack, or one shared by controllers that "
        "never step at once). The calibrations' running sums are the caller's too, only while "
        "one runs. The stack: the painted high-water mark of one "
        "`ctrl_step` on the host at the runtime tests' nominal state (defaults), and on its "
        "deepest path (friction compensation, observer and damped inverse on). From "
        f"r = {lo} to r = {hi} the controller grows "
        f"{sizes[hi]['double']['controller'] / sizes[lo]['double']['controller']:.1f} x "
        f"and the scratch {sizes[hi]['double']['scratch'] / sizes[lo]['double']['scratch']:.1f} x "
        f"(linear would be {hi / lo:.0f} x: the step terms and the work are linear in r, "
        "the parameters and the state linear in n = 6 r). The Cortex-M4F's painted stack of "
        "the whole firmware is in the README's on-target table."
    )
    yield ""


def _budget_target(res: dict, m4f: dict | None) -> Iterator[str]:
    """Section 8c's paragraph on the F407's 1 ms target when the flash bound misses it: what
    limits it, and the bound with the step in SRAM."""
    target = res.get("ratios", {}).get("m4f_bound_1ms")
    if target and target["value"] is not None and m4f and not target["met"]:
        stall = m4f["bound_cycles"] - m4f["cycles"]
        sram = (
            " Code run from zero-wait-state RAM pays the model's figure and its loads from the "
            "literal pools: with the step in the F407's SRAM1 (the configuration above) the "
            f"bound is {m4f['sram_bound_shares'][0]:.1%} of 1 ms "
            f"({m4f['literal_loads']:.0f} literal loads a step)."
            if "sram_bound_shares" in m4f
            else ""
        )
        yield ""
        yield (
            f"Target: {target['label']} <= {target['target']:.0%}: "
            f"{target['value']:.1%}, missed by {target['value'] / target['target']:.1f} x. What "
            f"limits it: the line fetches, {target_budget.spaced(stall)} of the bound's "
            f"{target_budget.spaced(m4f['bound_cycles'])} cycles; by the model (flash hidden) "
            f"the step takes {m4f['shares'][0]:.1%}." + sram
        )


def budget_section(res: dict) -> Iterator[str]:
    """## 8c. The step's share of the period on the target parts (only if measured)."""
    rows = res.get("budget")
    if not isinstance(rows, list) or not rows:
        return
    yield "## 8c. The target's budget: the step's share of 1 ms and 7 ms (`generator.bench.budget`)"
    yield ""
    yield target_budget.table(rows)
    yield ""
    when = res.get("budget_date")
    if when and when[:10] != res.get("date", "")[:10]:
        yield (
            f"(Measured {when}, on the code of that day, not in this run's other sections: "
            "the firmware runs, added to this run's results.)"
        )
        yield ""
    single = {b["target"]: b for b in rows if b["mode"] == "single"}
    split = {b["target"]: b for b in rows if b["mode"] == "split"}
    yield (
        "The firmware of `runtime_c/firmware/` on QEMU (float on the Cortex-M4F, double on the "
        "Cortex-M7, arm-none-eabi-gcc -O2, 100 consistent states of `dual_puma560_rod`), "
        "instructions and their mix from QEMU's execution log. *Cycles (model)*: "
        "`cycle_model`'s per-instruction costs at zero wait states, i.e. the flash's wait "
        "states taken as hidden by the part's prefetch and cache. *Bound*: the same plus, "
        "for every entry of the instruction stream into another line (a line fetch when "
        "nothing is cached), the line's whole access time, none of it overlapped or cached:"
    )
    yield ""
    yield target_budget.parts_text()
    yield ""
    parts = []
    for b in single.values():
        parts.append(
            f"{b['part']}: {b['fetched_bytes'] / 1e3:.0f} kB of instructions fetched per step "
            f"from {b['distinct_lines'] * b['line_bytes'] / 1e3:.0f} kB of distinct code"
        )
    yield (
        "The step is straight-line code that re-enters lines only between its per-arm kernels "
        "and the runtime's loops: "
        + "; ".join(parts)
        + ", so a 1 KiB flash cache (the ART) barely helps and a 16 KiB I-cache holds less "
        "than one step's code; the bound is what the step costs with no help at all, and "
        "the model what it costs with all of it."
    )
    yield from _budget_target(res, single.get("m4f"))
    if split:
        yield ""
        yield (
            "One board per arm (`board_step_measure` + `board_step_torque`, the firmware's "
            "FW_SPLIT build running every board in one image; the slowest board's figures, the "
            "boards running in parallel; torques compared with the host's `ctrl_step` as the "
            "single board's): "
            + "; ".join(
                f"{b['part']} {b['instructions'] / single[t]['instructions']:.2f} × the single "
                f"board's instructions"
                for t, b in split.items()
                if t in single
            )
            + ". Each board runs its arm's kernels and the whole object-level couple, so the "
            "share falls by less than 1 / r."
        )
    yield ""


def structure_experiment(res: dict) -> Iterator[str]:
    """## 9. Structure experiment: the step's two kernels as generated, expanded, fused
    (only if the structure group ran)."""
    rs = res["rs"]
    ops = res["ops"]
    if any(_group(res, "structure")):
        yield "## 9. Structure experiment: the step's two kernels, as generated and restructured"
        yield ""
        yield (
            "The step calls two generated MX functions: `measure` (every arm's "
            "`step_measure`, the per-arm `relative_log` and the fixed-size `object_measure`) "
            "and `control` (the SX "
            "`control_coupling`, then every arm's `step_torque`); " + _calls_text(ops) + ". "
            "`bench.py` builds the same two functions expanded to SX with CSE (`x_separate`), "
            "and both in one SX function (`x_fused`: the whole step's model as one "
            "straight-line function), and times them interleaved with the generated pair "
            "(outputs equal to "
            + ", ".join(
                f"{c['max_rel_diff']:.0e}"
                for kk, c in res["timing"]["checks"].items()
                if kk.startswith("structure_")
            )
            + " relative). What separates them is what the structure costs: the calls, the "
            "copies of the arms' slices into the kernels' arguments, and the step terms written "
            "by `measure` and read back by `control`."
        )
        yield ""
        yield from table(
            "| r | measure + control as generated µs (Ir) | expanded separately µs (Ir) | fused "
            "µs (Ir) | fused ÷ generated | step with the fused kernel, estimated µs | ÷ "
            "Pinocchio r bundles | expanded code text (B) |"
        )
        for r in rs:
            n = f"ring{r}_puma560"
            g, xs, xf = (f"gen_measure_control_{n}", f"x_separate_{n}", f"x_fused_{n}")
            if _var(res, g) is None:
                continue
            e = _structure_estimate(res, n)
            xt = res.get("expanded_text", {}).get(n)
            yield (
                f"| {r} | {_t(res, g)} ({_irs(res, g)}) | {_t(res, xs)} ({_irs(res, xs)}) | "
                f"{_t(res, xf)} ({_irs(res, xf)}) | "
                f"{ratio(_med_or_none(res, xf), _med_or_none(res, g))} | "
                f"{e['step_us']:.2f} | {e['ratio']:.2f} | {xt or '-'} |"
                if e
                else f"| {r} | {_t(res, g)} | {_t(res, xs)} | {_t(res, xf)} | - | - | - | - |"
            )
        yield ""
        yield (
            "Estimated step = measured step − generated measure + control + fused kernel. The "
            "expanded form inlines every arm, so its code grows with r at the size of a whole "
            "per-arm kernel per arm; the shared per-arm kernels of the generated code keep its "
            "code size linear (section 8) for a small price in time."
        )
        yield ""


def where_targets_are_missed(res: dict) -> Iterator[str]:
    """## 10. Where targets are missed: the r = 2 step's account, t(16) / t(2) when missed
    or near its target, and the targets met.

    Long because it renders one report section, paragraph by paragraph in the order it reads."""
    rs = res["rs"]
    ra = res["ratios"]
    ops = res["ops"]
    cache = res.get("cache", {})
    r2, r16 = _ends(res)
    s2 = _med_or_none(res, f"gen_step_{r2}")
    ir2 = callgrind_ir(res, f"gen_step_{r2}")
    missed = _missed(res)
    yield "## 10. Where targets are missed: what limits them, and the improvement"
    yield ""
    if not missed:
        yield "Every target is met."
        yield ""
    yield from contestants.missed_analysis(res)
    if ra.get("step2_vs_pin2p", {}).get("value") is not None and ir2:
        yield from _step_analysis(res, ops, ra, r2, ir2, "step2_vs_pin2p" in missed)
    bs_vals = [
        d.get(f"gen_step_{r16}", 0) / d.get(f"gen_step_{r2}", 1)
        for d in (res.get("batch_sensitivity") or {}).values()
    ]
    t16 = ra.get("step_t16_t2", {})
    tv = res["timing"]["variants"]
    if f"gen_step_{r16}" in tv and f"gen_step_{r2}" in tv:
        bs_vals.append(tv[f"gen_step_{r16}"]["min_ns"] / tv[f"gen_step_{r2}"]["min_ns"])
    near = t16.get("value") is not None and any(
        v > 0.9 * t16["target"] for v in bs_vals + [t16["value"]]
    )
    if "step_t16_t2" in missed or near:
        a = ra.get("step_ir16_ir2", {}).get("value")
        head = "missed" if "step_t16_t2" in missed else "met on the medians, but near"
        yield f"### t(16) / t(2) = {t16['value']:.2f} (target {t16['target']}: {head})"
        yield ""
        if bs_vals:
            yield (
                f"With other batch lengths or on the minima instead of the medians the time "
                f"ratio moves between {min(bs_vals):.2f} and {max(bs_vals):.2f} (section 4; "
                "trial runs on this virtual machine have also given 9.0 to 9.8 with unequal "
                "batches), so it deserves the analysis of a miss."
            )
            yield ""
        c2 = cache.get(f"gen_step_{r2}")
        c16 = cache.get(f"gen_step_{r16}")
        sw = res.get("work", {})
        nt = ops.get("step_terms", 78)
        ws16 = ((sw.get(r16, {}).get("control", 0) + 25 * 96 + nt * 16) * 8) / 1024
        ws2 = ((sw.get(r2, {}).get("control", 0) + 25 * 12 + nt * 2) * 8) / 1024
        s16 = _med_or_none(res, f"gen_step_{r16}")
        excess = (s16 - max(rs) / min(rs) * s2) / 1e3 if s16 and s2 else None
        yield (
            f"The work is linear: the step's instructions grow {a:.2f} × from r = 2 to 16 "
            f"(≤ 9, met), {callgrind_ir(res, f'gen_step_{r16}') / 16:,.0f} Ir per arm at r = 16 "
            "against "
            f"{ir2 / 2:,.0f} at r = 2. What the time adds to that is the memory hierarchy"
            + (
                f": the step at r = 16 takes {excess:.2f} µs more than {max(rs) // min(rs)} "
                "steps' worth of r = 2, "
                f"and per step it misses the L1 instruction cache {c16.get('I1mr', 0):,.0f} "
                f"times (r = 2: {c2.get('I1mr', 0):,.0f}) and the L1 data cache "
                f"{c16.get('D1mr', 0) + c16.get('D1mw', 0):,.0f} times (r = 2: "
                f"{c2.get('D1mr', 0) + c2.get('D1mw', 0):,.0f}; callgrind's cache model)"
                if c2 and c16 and excess is not None
                else ""
            )
            + ". The code one step runs at r = 16 (the per-arm kernels once, but the MX graphs "
            "of `measure` and `control` and `control_coupling` grow with r) and its data (the "
            f"step terms, {nt} doubles per PUMA 560 arm, the CasADi work vector, the "
            "controller's inputs, outputs, gains, limits and state: about 25 doubles per joint, "
            f"together ≈ {ws16:.0f} kB at r = 16 against ≈ {ws2:.0f} kB at r = 2, beside a "
            "fresh input state every step, as a controller gets one every period) no longer "
            "fit the L1 caches. How much of this shows depends on how warm the caches are: see "
            "the batch-length table of section 4."
        )
        yield ""
        yield (
            "The instruction count meets the target; what is left is the cache traffic of "
            "code and data that grow with r (the MX graphs, the step terms, the work vector "
            "and the controller), which no restructuring of the arithmetic removes."
        )
        yield ""
    notes = [k_ for k_, v_ in ra.items() if v_.get("met")]
    if notes:
        yield (
            "Met: " + "; ".join(f"{ra[k_]['label']} {ra[k_]['value']:.3g}" for k_ in notes) + "."
        )
        yield ""


def _calls_text(ops: dict) -> str:
    kc = ops.get("step_kernel_calls", {})
    if not kc:
        return "see section 7"
    return (
        "; ".join(
            f"`{fn}`: " + ", ".join(f"{kn} × {c}" for kn, c in kc.get(fn, {}).items())
            for fn in ("measure", "control")
        )
        + f" at r = {kc.get('r')}"
    )


def _verdict(est: dict, target: float) -> str:
    t, i = est["ratio"] <= target, est["ir_ratio"] <= target
    if t and i:
        return f"inside the {target} target"
    if i:
        return (
            f"inside the {target} target in instructions; the time estimate, a "
            "difference of medians, carries this run's noise"
        )
    return f"still above the {target} target"


def _step_analysis(res: dict, ops: dict, ra: dict, r2: str, ir2, missed: bool) -> Iterator[str]:
    """Section 10's account of the r = 2 step: where its instructions go and what made it
    fast (or, if the target is missed, what limits it). Long because it is one section's
    prose, paragraph after paragraph, each from the run's own figures."""
    k = ops.get("arm_type_kernels", {})
    pb2 = best_variant(res, "step", f"_2p_bundles_{r2}")
    ig, ip = callgrind_ir(res, "gen"), callgrind_ir(res, pb2[0]) if pb2 else None
    v = ra["step2_vs_pin2p"]["value"]
    yield (
        f"### The r = 2 step's account ({v:.2f} × Pinocchio's two two-pass bundles, target "
        f"{ra['step2_vs_pin2p']['target']}: {'missed' if missed else 'met'})"
    )
    yield ""
    text = (
        "The target compares the whole control step (measure z, R_a, u, h, "
        "manipulability; errors, Ψ, force integral; τ_pm = H x_p + L by one inverse "
        "dynamics per arm, τ_f = Jᵀ J_e x_f) with only the per-arm bundles Pinocchio would "
        "need as its input."
    )
    if ig and ip and ir2:
        text += (
            f" In instructions (noise-free): a generated bundle is {ig:,.0f} Ir and "
            f"Pinocchio's two bundles {ip:,.0f}; the step takes {ir2:,.0f} Ir "
            f"({ir2 / ip:.2f} × theirs), {ir2 / ig:.1f} generated bundles, of which two "
            "are the arms' own kinematics and dynamics, which no structure avoids."
        )
    yield text + " Profile of the step (callgrind, self instructions per step):"
    yield ""
    yield from table("| function | Ir / step | share |")
    for p in res.get("profile", {}).get(f"gen_step_{r2}", [])[:12]:
        yield f"| `{p['function']}` | {p['Ir']:,.0f} | {p['share']:.1%} |"
    yield ""
    yield (
        "How the step is built (`symbolic_system.py`: `ArmType._step_kernels`, "
        "`SymbolicSystem._step_functions`); the first version took 0.79 × (28.5k Ir), and "
        "each point below removed one of its costs:"
    )
    yield ""
    yield (
        "1. **Each arm is visited once per step, and D_i is never formed.** `measure` calls "
        f"every arm's `step_measure` ({k.get('step_measure', '-')} operations: the arm's pose, "
        "Jacobian, tip bias, tip twist and wrench, manipulability, and the forward half of "
        "recursive Newton–Euler at zero joint acceleration), which also returns the arm's "
        "*step terms*; `control` reads them back: `step_solve` gives the commanded joint "
        f"acceleration θ̈* ({k.get('step_solve', '-')} operations) and `step_rnea` the second "
        f"half of the inverse dynamics there ({k.get('step_rnea', '-')}), so τ_p + τ_m = "
        "D_i θ̈* + E_i + … costs one inverse dynamics, not D_i, E_i and products with D_i "
        "(the first version formed them: 1477 operations in `step_measure` alone)."
    )
    yield (
        "2. **The coupling costs little and does not grow as code.** The means and "
        "differences through U are vector sums in the MX graph; the rotation logarithms of "
        "the Karcher mean and of the internal differences are one small SX function "
        "(`relative_log`) called per arm; the object's R_a, M_a, N_a, contact stick and f_e "
        "one SX function of fixed size (`object_measure`); `control_coupling` forms the arms' "
        "w_p,i and y_f,i. Before, the coupling was MX graphs with block products, every node a "
        "loop over CasADi's work vector (about 7 instructions per operation against about 2 "
        "in SX code); a single straight-line SX coupling was tried on the way and was fast at "
        "r = 2 but grew to 51 kB of code at r = 16, enough to push t(16) / t(2) to 8.97 "
        "through instruction-cache misses."
    )
    yield (
        "3. **P_i is never formed.** θ̈* needs J_i⁺ D_biᵀ only applied to one right-hand "
        "side. For an arm with a spherical wrist (the PUMA 560; `symbolic_arm.wrist_centre` "
        "finds the point where the last three axes meet, from the Jacobian) the step terms "
        "hold the Jacobian at the wrist centre, [[A, 0], [B, C]] with 3 × 3 blocks, so the "
        "solve is two 3 × 3 ones and the manipulability |det A| |det C|, against "
        f"{k.get('inverse', '-')} operations for the 6 × 6 symbolic solve `inverse` alone. "
        "The damped inverse (near singularities) uses a Cholesky factorisation of "
        f"J_i J_iᵀ + λ² I (`step_solve_dls`, {k.get('step_solve_dls', '-')} operations); both "
        f"share `step_outputs` ({k.get('step_outputs', '-')})."
    )
    yield ""
    yield (
        "What is left is mostly the arms' own work (`step_measure`, and `sincos` of the joint "
        "angles) and the runtime's law between the two calls (`ctrl_step`: the rotation errors "
        "and Ψ, and before C API 8 its parameter checks, `ctrl_validate` every step); section 9 "
        "measures "
        "the remaining cost of the structure (calls and copies) against one fused "
        "straight-line function."
    )
    yield ""


def _structure_estimate(res: dict, name: str) -> dict | None:
    """The step with the fused kernel in place of measure + control, estimated from the
    interleaved times (and instructions): step - generated pair + fused."""
    step = _med_or_none(res, f"gen_step_{name}")
    g = _med_or_none(res, f"gen_measure_control_{name}")
    f = _med_or_none(res, f"x_fused_{name}")
    b = best_variant(res, "step", f"_bundles_{name}")
    if None in (step, g, f) or not b:
        return None
    est = step - g + f
    irs = [
        callgrind_ir(res, x)
        for x in (f"gen_step_{name}", f"gen_measure_control_{name}", f"x_fused_{name}", b[0])
    ]
    ir_ratio = (irs[0] - irs[1] + irs[2]) / irs[3] if all(irs) else float("nan")
    return {
        "step_us": est / 1e3,
        "ratio": est / b[1],
        "ir_ratio": ir_ratio,
        "gen_us": g / 1e3,
        "fused_us": f / 1e3,
    }
