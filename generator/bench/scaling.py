"""How the model's cost grows with the arm count r: build time and operation counts of the
symbolic model (``model_cost``), generation time and text size of the emitted C (``code_size``),
on the ring systems of ``generator.description.ring``."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ..codegen.emit import generate_system
from ..description.ring import ring_system
from ..model.operations import executed_operation_count
from ..model.symbolic_system import SymbolicSystem
from ..resources import runtime_dir, runtime_sources


def model_cost(r: int) -> dict:
    """Build time and the arithmetic operations the emitted C of the main Functions executes
    (``executed_operation_count``; expanded to SX, the arms' geometry would fold into the shared
    kernels and the count would be the folded one, with inputs and outputs besides)."""
    system = ring_system(r)
    t0 = time.perf_counter()
    model = SymbolicSystem(system)
    build = time.perf_counter() - t0
    out = {"r": r, "n": system.n, "build_s": build}
    for name in ("u", "Jdot_qdot", "H", "L", "sensor"):
        out[name] = executed_operation_count(getattr(model, name))
    return out


def code_size(
    rs=(2, 3, 4, 8, 16),
    work_dir: str | Path | None = None,
    cross: bool = True,
    quiet: bool = False,
    repeat: int = 3,
) -> list[dict]:
    """Generation time (best of ``repeat``, model build + emission + post-processing, files
    not written) and text size (gcc -O2 x86-64; arm-none-eabi-gcc -Os Cortex-M7 double and
    Cortex-M4F float) of ring systems of r PUMA 560 (``generator.description.ring``)."""
    rows = []
    base = Path(work_dir) if work_dir else Path(tempfile.mkdtemp(prefix="multiarm-scaling-"))
    for r in rs:
        system = ring_system(r)
        out = base / system.name
        runs = [generate_system(system, None, quiet=True).timings for _ in range(repeat)]
        best = min(runs, key=lambda t: t["total_s"])
        res = generate_system(system, out, quiet=True)
        row = {
            "r": r,
            "n": system.n,
            "generate_s": best["total_s"],
            "model_s": best["model_s"],
            "c_kB": len(res.files[f"{system.name}.c"]) / 1024,
        }
        src = out / f"{system.name}.c"
        obj = out / "x86.o"
        subprocess.run(["gcc", "-std=c99", "-O2", "-c", str(src), "-o", str(obj)], check=True)
        row["text_x86_O2"] = text_size(["size", str(obj)])
        if cross and shutil.which("arm-none-eabi-gcc"):
            obj = out / "m7.o"
            subprocess.run(
                [
                    "arm-none-eabi-gcc",
                    "-std=c99",
                    "-Os",
                    "-mcpu=cortex-m7",
                    "-mfpu=fpv5-d16",
                    "-mfloat-abi=hard",
                    "-mthumb",
                    "-c",
                    str(src),
                    "-o",
                    str(obj),
                ],
                check=True,
            )
            row["text_m7_Os"] = text_size(["arm-none-eabi-size", str(obj)])
            obj = out / "m4f.o"
            subprocess.run(
                [
                    "arm-none-eabi-gcc",
                    "-std=c99",
                    "-Os",
                    "-mcpu=cortex-m4",
                    "-mfpu=fpv4-sp-d16",
                    "-mfloat-abi=hard",
                    "-mthumb",
                    f"-D{system.name.upper()}_SINGLE_PRECISION=1",
                    "-c",
                    str(src),
                    "-o",
                    str(obj),
                ],
                check=True,
            )
            row["text_m4f_Os_float"] = text_size(["arm-none-eabi-size", str(obj)])
        if not quiet:
            print(row, file=sys.stderr, flush=True)
        rows.append(row)
    return rows


_STEP_MAIN = """#include "multiarm_runtime.h"
static MA(controller) c;
static MA(ctrl_input) in;
static MA(ctrl_output) out;
int main(int argc, char **argv) {
  (void)argv;
  %s
  return 0;
}
"""


def step_text_size(
    folder: str | Path, runtime: str | Path | None = None, cc: str = "gcc"
) -> dict[str, int]:
    """The x86-64 text reachable from ``<prefix>_ctrl_step``: the generated folder and the
    runtime built with ``-O2 -ffunction-sections -fdata-sections`` and linked with
    ``--gc-sections`` into a main that calls ctrl_step, less the same main without the call
    (libc start-up cancels; libm is shared, so sin, cos, ... are not counted). Returns
    {"step": bytes, "with": ..., "without": ...} (``size``'s text, read-only data included)."""
    folder = Path(folder)
    runtime = Path(runtime) if runtime else runtime_dir()
    manifest = json.loads((folder / "manifest.json").read_text())
    prefix = manifest["prefix"]
    model_sources = [str(folder / s) for s in manifest["files"]["sources"]]
    sources = model_sources + [str(s) for s in runtime_sources(runtime)]
    flags = [
        "-std=c99",
        "-O2",
        "-ffunction-sections",
        "-fdata-sections",
        f"-I{folder}",
        f"-I{runtime / 'include'}",
        f"-DMULTIARM_PREFIX={prefix}",
        f"-DMULTIARM_PREFIX_UPPER={prefix.upper()}",
        f'-DMULTIARM_MODEL_HEADER="{manifest["files"]["header"]}"',
    ]
    sizes = {}
    with tempfile.TemporaryDirectory(prefix="multiarm-step-text-") as tmp:
        # the model and the runtime are compiled once; only the two mains differ
        objs = [str(Path(tmp) / f"{k}.o") for k in range(len(sources))]
        for src, obj in zip(sources, objs, strict=True):
            subprocess.run([cc, *flags, "-c", src, "-o", obj], check=True)
        for key, body in (
            ("without", ""),
            ("with", "if (argc > 99) return MA(ctrl_step)(&c, &in, &out);"),
        ):
            main, exe = Path(tmp) / f"{key}.c", Path(tmp) / key
            main.write_text(_STEP_MAIN % body)
            subprocess.run(
                [cc, *flags, str(main), *objs, "-Wl,--gc-sections", "-lm", "-o", str(exe)],
                check=True,
            )
            sizes[key] = text_size(["size", str(exe)])
        runtime_objs = objs[len(model_sources) :]
        parts = _step_symbols(
            Path(tmp) / "with", Path(tmp) / "without", runtime_objs, folder, prefix
        )
    return {"step": sizes["with"] - sizes["without"], **sizes, **parts}


STEP_PARTS = (
    (
        "per-arm kernels",
        ("_step_measure", "_step_solve", "_step_outputs", "_rnea", "_step_torque"),
    ),
    ("damped path", ("_step_solve_dls", "_step_torque_dls", "control_dls")),
    ("object level", ("object_measure", "object_pose", "relative_log", "control_coupling")),
    ("generated glue", ("measure", "control")),
)
"""How ``step_text_size`` groups the generated code the step reaches, by the CasADi Function
(or typed wrapper) a symbol implements: the first group one of whose endings it has; the
runtime's symbols, the generated constants and the rest are groups of their own."""


def kernel_names(c_file: Path) -> dict[str, str]:
    """casadi_fN -> the CasADi Function it implements, from the comments of a generated .c."""
    text = c_file.read_text()
    return {
        m.group(2): m.group(1)
        for m in re.finditer(r"/\* (\w+):\([^\n]*\*/\nstatic int casadi_(f\d+)\(", text)
    }


def _symbols(binary: Path) -> dict[str, int]:
    """Code and read-only data symbols of a binary: name -> bytes (``nm``)."""
    out = subprocess.run(
        ["nm", "--size-sort", "-S", "-t", "d", str(binary)],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    syms = {}
    for line in out.splitlines():
        f = line.split()
        if len(f) == 4 and f[2] in "tTrR":
            syms[f[3]] = syms.get(f[3], 0) + int(f[1])
    return syms


def _step_symbols(with_: Path, without: Path, runtime_objs: list[str], folder: Path, prefix: str):
    """The symbols only the main calling ctrl_step has, named and grouped (``STEP_PARTS``):
    {"parts": {group: bytes}, "symbols": [[name, bytes, group], ...] largest first}. The
    symbols do not add up to the text size: ``size`` also counts unwinding tables and
    alignment."""
    base, own = _symbols(without), _symbols(with_)
    runtime = {sym for obj in runtime_objs for sym in _symbols(Path(obj))}
    names = kernel_names(folder / f"{prefix}.c")
    rows = []
    for sym, size in own.items():
        if sym in base:
            continue
        plain = sym.split(".")[0]
        km = re.match(rf"{prefix}_cs_(f\d+)$", plain)
        name = names.get(km.group(1), plain) if km else plain
        if plain in runtime or sym in runtime:
            group = "runtime"
        elif re.match(rf"{prefix}_cs_(zeros|c\d+)$", plain):
            group = "constants"
        else:
            bare = name.removesuffix("_casadi")
            group = next(
                (g for g, ends in STEP_PARTS if any(bare.endswith(e) for e in ends)), "other"
            )
        rows.append([name, size, group])
    rows.sort(key=lambda r: -r[1])
    parts: dict[str, int] = {}
    for _, size, group in rows:
        parts[group] = parts.get(group, 0) + size
    return {"parts": parts, "symbols": rows}


def text_size(cmd: list[str]) -> int:
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return int(out.strip().split("\n")[-1].split()[0])


def code_size_table(rows: list[dict]) -> str:
    head = (
        "| r | n | generation (s) | of which model (s) | .c (kB) | text gcc -O2 x86-64 (B) "
        "| text arm -Os M7 double (B) | text arm -Os M4F float (B) |\n"
        "|---|---|---|---|---|---|---|---|"
    )
    lines = [head]
    for w in rows:
        lines.append(
            f"| {w['r']} | {w['n']} | {w['generate_s']:.2f} | {w['model_s']:.2f} | "
            f"{w['c_kB']:.0f} | {w['text_x86_O2']} | {w.get('text_m7_Os', '-')} | "
            f"{w.get('text_m4f_Os_float', '-')} |"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(
        prog="python -m generator.bench.scaling",
        description="generation time and text size against r",
    )
    parser.add_argument("rs", nargs="*", type=int, default=[2, 3, 4, 8, 16])
    args = parser.parse_args()
    print(code_size_table(code_size(args.rs)))
