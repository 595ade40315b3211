"""``multiarm gains``: the synthesised gains of a system, their margins and predicted RMS; with
``--update`` the presets' committed tables rewritten (``control.gain_tables``).

The synthesis (``control.synthesis``) searches the law's gains on the whole cell's loop model
(``control.cell_model``) for GM ≥ 6 dB and PM ≥ 45° on every channel and the smallest
predicted RMS of the targets' quantities. The tables shipped for the presets are its output at
the paper's 7 ms and at 1 ms on the realistic profile; any other system, period or profile is
synthesised on first use and cached.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

PRESETS = ("dual_puma560_rod", "dual_panda_rod", "triple_puma560_plate", "quad_puma560_plate")
"""The systems whose tables are committed."""
PERIODS = (0.007, 0.001)
"""s: the periods of the committed tables (the paper's cell, today's torque-controlled arms)."""
EXPERIMENTS = ("track", "press")
"""The experiments synthesised (surface takes press's: the same law on the same cell)."""


def design_profile(period: float):
    """The profile gains are designed on: the realistic one, its encoders timed by ``period``
    (``plant.hardware.timed``)."""
    from ..plant.hardware import timed
    from ..plant.profile import PlantProfile

    return timed(PlantProfile.realistic(), period)


def _row(e: dict) -> str:
    g, p = e["gains"], e["predicted_rms"]
    marg = "  ".join(
        f"{k} {_num(v['gm_db'])} dB / {_num(v['pm_deg'])}°" for k, v in e["margins"].items()
    )
    wn = math.sqrt(g["kp"][0])
    text = (
        f"{e['experiment']:6s} {e['period_s'] * 1e3:g} ms  {'met' if e['met'] else 'NOT met'}\n"
        f"  K_p {g['kp'][0]:.4g} s⁻² (ω_n {wn:.3g} rad/s), K_d {g['kd'][0]:.4g} s⁻¹; internal "
        f"K_f {g['kf_internal'][0]:.3g}/{g['kf_internal'][1]:.3g}, K_i {g['ki_internal'][0]:.3g}/"
        f"{g['ki_internal'][1]:.3g} s⁻¹; contact K_f {g['kf'][0]:.3g}, K_v {g['kv'][0]:.3g} N s/m;"
        f" wrist {g['filter_hz']:g} Hz, observer {g['dob_hz']:g} Hz\n"
        f"  margins: {marg}\n"
        f"  predicted RMS: internal {p['force']:.3g} N / {p['moment']:.3g} N m, position "
        f"{p['position'] * 1e3:.3g} mm, orientation {math.degrees(p['orientation']):.3g}°"
        + (f", contact {p['contact']:.3g} N" if p.get("contact") else "")
    )
    if e["failing"]:
        text += "\n  short of the floors: " + ", ".join(e["failing"])
    return text


def _num(x) -> str:
    return "∞" if x is None else f"{x:.1f}"


def _cmd_gains(args) -> int:
    from ...description.system import load_system
    from ..control import gain_tables

    if args.update:
        return _update(args)
    system = load_system(args.system)
    entries = []
    for exp in args.experiments:
        from ..control.gain_rule import system_gains

        profile = design_profile(args.period)
        base = system_gains(system, exp, profile, args.period, checked=False)
        entries.append(gain_tables.synthesised(system, exp, profile, args.period, base=base))
    if args.json:
        print(json.dumps(entries, indent=1))
    else:
        print(f"{system.name}: gains synthesised on the whole cell's loop model")
        print("\n".join(_row(e) for e in entries))
    return 0 if all(e["met"] for e in entries) else 1


def _update(args) -> int:
    """Rewrite the committed tables (every preset, period and experiment)."""
    from ...description.system import load_system
    from ...files import replace_atomically
    from ..control import gain_tables
    from ..control.gain_rule import system_gains
    from ..control.synthesis import synthesise

    for name in args.presets or PRESETS:
        system = load_system(name)
        entries = []
        for period in PERIODS:
            profile = design_profile(period)
            for exp in EXPERIMENTS:
                base = system_gains(system, exp, profile, period, checked=False)
                res = synthesise(system, exp, profile, period, start=base)
                k = gain_tables.key(system, exp, profile, period)
                entries.append(gain_tables.entry(res, k, exp))
                print(_row(entries[-1]), flush=True)
        doc = {
            "system": name,
            "written_by": "multiarm gains --update (generator.simulation.control.synthesis)",
            "version": gain_tables.VERSION,
            "entries": entries,
        }
        path = Path(gain_tables.TABLES) / f"{name}.json"
        replace_atomically(path, (json.dumps(doc, indent=1) + "\n").encode())
        print(f"wrote {path}", file=sys.stderr)
    return 0


def add_gains_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``multiarm gains``."""
    from ...arguments import positive_float

    p = subparsers.add_parser(
        "gains",
        help="the synthesised gains of a system: margins per channel and predicted RMS",
        description=__doc__.split("\n\n")[0],
    )
    p.add_argument(
        "--system",
        default="dual_puma560_rod",
        help="preset name or system file (default the paper's)",
    )
    p.add_argument(
        "--experiments",
        type=lambda s: [x.strip() for x in s.split(",") if x.strip()],
        default=list(EXPERIMENTS),
        help="comma-separated: track, press (default both)",
    )
    p.add_argument(
        "--period", type=positive_float, default=0.007, help="control period in s (default 0.007)"
    )
    p.add_argument("--json", action="store_true", help="print the entries as JSON")
    p.add_argument(
        "--update",
        action="store_true",
        help="re-synthesise the presets' committed tables (generator/presets/gains)",
    )
    p.add_argument("--presets", nargs="*", help="with --update: only these presets (default all)")
    p.set_defaults(func=_cmd_gains)
    return p


__all__ = ["EXPERIMENTS", "PERIODS", "PRESETS", "add_gains_parser", "design_profile"]
