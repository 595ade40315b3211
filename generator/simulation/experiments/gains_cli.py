"""``multiarm gains``: the synthesised gains of a system, their margins and predicted RMS.

The synthesis (``control.synthesis``) searches the law's gains on the whole cell's loop model
(``control.cell_model``) for GM ≥ 6 dB and PM ≥ 45° on the loop broken at every joint and the
smallest predicted RMS of the targets' quantities, on the realistic profile at the period
given; synthesised once per cell and cached (``control.gain_tables``). ``multiarm simulate
--gains synthesis`` runs with them (the default stays the gain rule: see docs/loop_model.md,
"Gain synthesis", for what each does on which system).
"""

from __future__ import annotations

import argparse
import json
import math


def design_profile(period: float):
    """The profile gains are designed on: the realistic one, its encoders timed by ``period``
    (``plant.hardware.timed``)."""
    from ..plant.hardware import timed
    from ..plant.profile import PlantProfile

    return timed(PlantProfile.realistic(), period)


def _row(e: dict) -> str:
    g, p = e["gains"], e["predicted_rms"]
    m = e["margins"]
    marg = f"joint {_num(m['joint']['gm_db'])} dB / {_num(m['joint']['pm_deg'])}° (the floors' "
    marg += "channel); the law's channels, coupled: " + "  ".join(
        f"{k} {_num(v['gm_db'])} dB / {_num(v['pm_deg'])}°" for k, v in m.items() if k != "joint"
    )
    wn = math.sqrt(g["kp"][0])
    text = (
        f"{e['experiment']:6s} {e['period_s'] * 1e3:g} ms  {'met' if e['met'] else 'NOT met'}\n"
        f"  K_p {g['kp'][0]:.4g} s⁻² (ω_n {wn:.3g} rad/s), K_d {g['kd'][0]:.4g} s⁻¹, pose "
        f"integral K_iz {g.get('ki_z', (0.0,))[0]:.3g} s⁻³; internal "
        f"K_f {g['kf_internal'][0]:.3g}/{g['kf_internal'][1]:.3g}, K_i {g['ki_internal'][0]:.3g}/"
        f"{g['ki_internal'][1]:.3g} s⁻¹; contact K_f {g['kf'][0]:.3g}, K_v {g['kv'][0]:.3g} N s/m;"
        f" wrist {g['filter_hz']:g} Hz, observer {g['dob_hz']:g} Hz, velocity lag "
        f"{g.get('velocity_lag', 0.0) * 1e3:.3g} ms\n"
        f"  margins: {marg}\n"
        f"  predicted RMS: internal {p['force']:.3g} N / {p['moment']:.3g} N m, position "
        f"{p['position'] * 1e3:.3g} mm, orientation {math.degrees(p['orientation']):.3g}°"
        + (f", contact {p['contact']:.3g} N" if p.get("contact") else "")
    )
    if "predicted_rms_p95" in e:
        q = e["predicted_rms_p95"]
        text += (
            f"\n  at the 95th percentile of the model error's draws: internal {q['force']:.3g} N / "
            f"{q['moment']:.3g} N m, position {q['position'] * 1e3:.3g} mm, orientation "
            f"{math.degrees(q['orientation']):.3g}°"
        )
    if e["failing"]:
        text += "\n  short of the floors: " + ", ".join(e["failing"])
    return text


def _num(x) -> str:
    return "∞" if x is None else f"{x:.1f}"


def _cmd_gains(args) -> int:
    from ...description.system import load_system
    from ..control.gain_rule import derive
    from .scenarios import reference_path

    system = load_system(args.system)
    profile = design_profile(args.period)
    entries = [
        derive(
            system, exp, profile, args.period, design="synthesis", path=reference_path(system, exp)
        ).synthesis
        for exp in args.experiments
    ]
    if args.json:
        print(json.dumps(entries, indent=1))
    else:
        print(f"{system.name}: gains synthesised on the whole cell's loop model")
        print("\n".join(_row(e) for e in entries))
    return 0 if all(e["met"] for e in entries) else 1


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
        default=["track", "press"],
        help="comma-separated: track, press (default both)",
    )
    p.add_argument(
        "--period", type=positive_float, default=0.007, help="control period in s (default 0.007)"
    )
    p.add_argument("--json", action="store_true", help="print the entries as JSON")
    p.set_defaults(func=_cmd_gains)
    return p


__all__ = ["add_gains_parser", "design_profile"]
