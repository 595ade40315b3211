"""The controller's RAM against r: ``sizeof(<prefix>_controller)`` (what lasts between steps),
its committed parameters, the caller's scratch (``<prefix>_ctrl_scratch``: what one step works
in), and the stack one control step uses.

For each generated folder (the bench's ring systems): on the host (gcc -O2, x86-64, double and
float) a probe prints the sizes of the controller, of its committed parameters
(``<prefix>_ctrl_params``) and of the scratch, and the stack
high-water mark of one ``ctrl_step`` (the probe paints 128 kB below its frame, steps, and finds
the deepest byte written; its own frame is measured the same way without the step and taken
out), at the runtime tests' nominal state (``t_nominal_input``) with the defaults, and again
with the friction compensation, the observer and the damped inverse on (the deepest path: the
friction's J⁺ is an n × 6r local). On the Cortex-M4F (float) and Cortex-M7 (double)
(arm-none-eabi-gcc) the sizes are read from a cross-compiled probe's symbol sizes (``nm -S``),
as they cannot run there; the README's on-target table has their painted stack.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

from ..resources import runtime_dir, runtime_sources

PROBE = r"""#include "test_util.h"
static controller c;
static ctrl_input in;
static ctrl_output out;
#define PAINT 131072
__attribute__((noinline)) static void paint(void) {
  volatile unsigned char buf[PAINT];
  size_t i;
  for (i = 0; i < PAINT; ++i) buf[i] = 0xA5;
}
__attribute__((noinline)) static size_t scan(void) {
  volatile unsigned char buf[PAINT];
  size_t i;
  for (i = 0; i < PAINT && buf[i] == 0xA5; ++i) {
  }
  return PAINT - i;
}
int main(void) {
  size_t own, nominal, deepest;
  int i, rc;
  ctrl_params p;
  t_init(&c, &p);
  if (MA(ctrl_commit)(&c, &p) != MA_CTRL_OK) return 3;
  t_nominal_input(&c, &in);
  paint();
  own = scan();
  paint();
  rc = MA(ctrl_step)(&c, &in, &out);
  nominal = scan();
  for (i = 0; i < MA_N; ++i) {
    p.fr_viscous[i] = (real)0.2;
    p.fr_coulomb_pos[i] = (real)0.5;
    p.fr_coulomb_neg[i] = (real)-0.5;
  }
  p.manipulability_min = (real)1e9;
  p.dob_cutoff = (real)10;
  for (i = 0; i < MA_NU; ++i) in.u_d[i] = (real)0.01;
  if (MA(ctrl_commit)(&c, &p) != MA_CTRL_OK) return 4;
  MA(ctrl_reset)(&c);
  for (i = 0; i < 4; ++i) rc |= MA(ctrl_step)(&c, &in, &out);
  paint();
  rc |= MA(ctrl_step)(&c, &in, &out);
  deepest = scan();
  printf("{\"controller\": %zu, \"params\": %zu, \"scratch\": %zu, \"stack\": %zu, "
         "\"stack_deepest\": %zu, \"rc\": %d}\n", sizeof c, sizeof c.active,
         sizeof(MA(ctrl_scratch)), nominal - own, deepest - own, rc);
  return 0;
}
"""

CROSS_PROBE = r"""#include "multiarm_runtime.h"
char MA(probe_controller)[sizeof(MA(controller))];
char MA(probe_params)[sizeof(MA(ctrl_params))];
char MA(probe_scratch)[sizeof(MA(ctrl_scratch))];
"""

TARGETS = {
    "m4f": (["-mcpu=cortex-m4", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard", "-mthumb"], 1),
    "m7": (["-mcpu=cortex-m7", "-mfpu=fpv5-d16", "-mfloat-abi=hard", "-mthumb"], 0),
}
"""Cortex-M targets of the sizes: flags and the precision macro's value (float on the M4F)."""


def _flags(folder: Path, runtime: Path, prefix: str, single: int) -> list[str]:
    return [
        "-std=c99",
        "-O2",
        f"-I{folder}",
        f"-I{runtime / 'include'}",
        f"-I{runtime / 'tests'}",
        f"-DMULTIARM_PREFIX={prefix}",
        f"-DMULTIARM_PREFIX_UPPER={prefix.upper()}",
        f'-DMULTIARM_MODEL_HEADER="{prefix}.h"',
        f"-D{prefix.upper()}_SINGLE_PRECISION={single}",
    ]


def host_ram(folder: Path, precision: str, runtime: Path, tmp: Path) -> dict:
    """The host probe's sizes and stack (bytes) for one folder and precision."""
    prefix = json.loads((folder / "manifest.json").read_text())["prefix"]
    probe, exe = tmp / "probe.c", tmp / f"probe_{prefix}_{precision}"
    probe.write_text(PROBE)
    sources = [str(folder / f"{prefix}.c"), *map(str, runtime_sources(runtime)), str(probe)]
    flags = _flags(folder, runtime, prefix, 1 if precision == "float" else 0)
    # -z now: libm bound at load, so that the first step's stack is the step's own and not the
    # lazy binder's (which saves the vector registers on it: 4.5 kB measured on a step whose
    # own high-water mark is 2.5 kB)
    subprocess.run(["gcc", *flags, *sources, "-lm", "-Wl,-z,now", "-o", str(exe)], check=True)
    out = json.loads(subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout)
    if out.pop("rc"):
        raise RuntimeError(f"the RAM probe's steps faulted on {folder}")
    return out


def target_sizes(folder: Path, target: str, runtime: Path, tmp: Path) -> dict | None:
    """sizeof the controller, its committed parameters and the scratch on a Cortex-M target (from
    the symbol sizes of a cross-compiled probe), or None without arm-none-eabi-gcc."""
    if not shutil.which("arm-none-eabi-gcc"):
        return None
    prefix = json.loads((folder / "manifest.json").read_text())["prefix"]
    arch, single = TARGETS[target]
    src, obj = tmp / "cross_probe.c", tmp / f"cross_{prefix}_{target}.o"
    src.write_text(CROSS_PROBE)
    flags = _flags(folder, runtime, prefix, single)
    subprocess.run(["arm-none-eabi-gcc", *flags, *arch, "-c", str(src), "-o", str(obj)], check=True)
    nm = subprocess.run(
        ["arm-none-eabi-nm", "-S", "-t", "d", str(obj)], check=True, capture_output=True, text=True
    ).stdout
    sizes = {
        m.group(2): int(m.group(1))
        for m in re.finditer(rf"^\d+ (\d+) \w {prefix}_probe_(\w+)$", nm, re.M)
    }
    return {k: sizes[k] for k in ("controller", "params", "scratch")}


def controller_ram(folders: list[Path], runtime: Path | None = None) -> list[dict]:
    """Per folder: r, the host probe's figures in double and float, and the Cortex-M sizes."""
    runtime = Path(runtime) if runtime else runtime_dir()
    rows = []
    with tempfile.TemporaryDirectory(prefix="multiarm-ram-") as tmp:
        for folder in map(Path, folders):
            manifest = json.loads((folder / "manifest.json").read_text())
            row = {"system": manifest["system"], "r": manifest["r"], "n": manifest["n"]}
            for precision in ("double", "float"):
                row[precision] = host_ram(folder, precision, runtime, Path(tmp))
            for target in TARGETS:
                row[target] = target_sizes(folder, target, runtime, Path(tmp))
            rows.append(row)
    return rows


def ram_table(rows: list[dict]) -> str:
    """The Markdown table of ``controller_ram``'s rows."""
    lines = [
        "| r | n | controller x86-64 double (B) | of which committed parameters | "
        "scratch (caller's) | float: controller / parameters / scratch (B) | M4F float: "
        "controller / scratch (B) | M7 double (B) | step stack x86-64 double / float (B) | "
        "deepest path double / float (B) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]

    def pair(t: dict | None) -> str:
        return f"{t['controller']} / {t['scratch']}" if t else "-"

    for row in rows:
        d, f = row["double"], row["float"]
        lines.append(
            f"| {row['r']} | {row['n']} | {d['controller']} | {d['params']} | {d['scratch']} | "
            f"{f['controller']} / {f['params']} / {f['scratch']} | "
            f"{pair(row.get('m4f'))} | {pair(row.get('m7'))} | "
            f"{d['stack']} / {f['stack']} | {d['stack_deepest']} / {f['stack_deepest']} |"
        )
    return "\n".join(lines)
