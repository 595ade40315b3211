"""BENCHMARKS.md's sections on the strongest contestants (issue 15): Pinocchio's two-pass
sequence, Pinocchio's own code generation (the per-arm kernels and the step composed from
them), the cold step and the step's footprint. ``report.write_report`` places them; every
number comes from the results dictionary of ``run.run_benchmarks``."""

from __future__ import annotations

from collections.abc import Iterator

from .results import arm_count_of, best_variant, callgrind_ir, median_ns, ratio, table
from .scaling import STEP_PARTS

WARM_COLD = (("step", ""), ("step_cold", "cold_"))
"""(timing group, variant-name prefix) of the warm and the cold step measurements."""


def _us(ns) -> str:
    return "-" if ns is None else f"{ns / 1e3:.2f}"


def step_contestants(res: dict, name: str, group: str, pre: str) -> dict:
    """The step's contestants at one system in one group: the generated step, the composed
    one, the one on Pinocchio's C++ API, Pinocchio's fastest two-pass and four-pass bundles
    (name -> median ns or None)."""
    two = best_variant(res, group, f"_2p_bundles_{name}", f"{pre}pin")
    sep = best_variant(res, group, f"_sep_bundles_{name}", f"{pre}pin")
    return {
        "gen": median_ns(res, f"{pre}gen_step_{name}"),
        "pcg": median_ns(res, f"{pre}pcg_step_{name}"),
        "pinapi": median_ns(res, f"{pre}pin_step_{name}"),
        "pin2p": two[1] if two else None,
        "pinsep": sep[1] if sep else None,
    }


def method(res: dict) -> Iterator[str]:
    """The Method bullets on the contestants of issue 15."""
    pcg = res.get("pcg", {})
    meta = res["timing"]["meta"]
    yield (
        "- **Pinocchio's fastest call sequence** (`2p`, `benchmarks/pin_model.hpp`): two passes "
        "over the arm. `crba` in the WORLD convention leaves, beside D, the joint placements "
        "and world joint Jacobians, so `updateFramePlacement` and `getFrameJacobian` "
        "(LOCAL_WORLD_ALIGNED) give T and J without a pass; `nonLinearEffects` gives E and on "
        "the way every joint's velocity and acceleration at q̈ = 0 with gravity as the base "
        "acceleration, from which the hand's classical acceleration is read and g added back "
        "to its linear part (J̇θ̇). It is compared with the generated bundle at every state "
        "like the other sequences."
    )
    if "kernel_sets" in pcg:
        yield (
            "- **Pinocchio's own code generation** (`pcg`, `benchmarks/pin_codegen.cpp`): its "
            "templates instantiated on `casadi::SX` in C++ (the `pin` wheel has no "
            "`pinocchio.casadi`), for the same model, as CasADi Functions with CSE: the "
            "bundle by the two-pass sequence, D + E (`crba` + `nonLinearEffects`) as one "
            "Function and as two, and the inverse dynamics (`rnea`), emitted by CasADi's "
            "CodeGenerator. The generator's own per-arm model is emitted by the same "
            "CodeGenerator with the same options (`gen_*`: its bundle, D + E, D, E and its "
            f"inverse dynamics, {pcg.get('id_source', '')}); both sets are compiled at the "
            "bench's flags and called through `benchmarks/bench_kernels.c`. The generator "
            "program compiles once (a few minutes) into the build cache."
        )
        yield (
            "- **The step composed from Pinocchio-codegen kernels** (`pcg_step`, "
            "`generator/bench/composed_step.py`): the same runtime `ctrl_step`, compiled "
            "unchanged, on a generated folder `<prefix>_pcg` whose `measure`, `control` and "
            "`control_dls` are replaced: `measure` calls per arm the Pinocchio-codegen bundle "
            "(T, J, J̇θ̇, D, E), then one SX Function of the law that forms p_bi, R_bi, s_bi, "
            "f_bi, the manipulability and the arm's step terms from them, then the model's own "
            "object-level `couple` (inlined, as the generated `measure` has it); `control` the "
            "model's `couple_control`, then per arm law (7)'s rows from the terms with the "
            "generated step's algebra (P_i y by two 3 × 3 solves at the wrist centre). So only "
            "the per-arm quantities come from Pinocchio; the folder is otherwise "
            "`codegen.emit.generate_system`'s, emitted by the same CasADi code generator. Its "
            "torques are compared with the generated step's at every state (fresh "
            "controllers, the same inputs): " + _torque_checks(res, "pcg") + " relative."
        )
    else:
        yield f"- **Pinocchio's own code generation**: not built ({pcg.get('unavailable')})."
    yield from _pin_step_method(res)
    yield (
        "- **Cold** (group `step_cold`): every step variant again, one call per repetition "
        f"after evicting the caches as a 7 ms period of other work would (a write to every "
        f"64-byte line of a {meta.get('evict_mb', 16):.0f} MB buffer, then 128 kB of "
        "straight-line code for the instruction cache); only the call is timed (with the "
        "clock's own cost, a few tens of ns, in every variant alike). The same eviction "
        "precedes every call of the cold callgrind runs (instruction-cache misses per step)."
    )


def _torque_checks(res: dict, twin: str) -> str:
    """The harness's torque checks of a step's twin (``pcg``, ``pin``) against the generated
    step: "<system> <largest relative difference>", comma-separated."""
    pre = f"step_{twin}_"
    return ", ".join(
        f"{k[len(pre) :]} {c['tau']:.0e}"
        for k, c in res["timing"]["checks"].items()
        if k.startswith(pre)
    )


def _pin_step_method(res: dict) -> Iterator[str]:
    """The Method bullet on the step on Pinocchio's C++ API (issue 29)."""
    if not res.get("pin_steps"):
        yield "- **The law on Pinocchio's C++ API**: not built (no Pinocchio headers or Eigen)."
        return
    yield (
        "- **The law on Pinocchio's C++ API** (`pin_step`, `benchmarks/pin_step.cpp`, "
        "`benchmarks/bench_pin_step.c`): the same runtime `ctrl_step`, compiled unchanged, on a "
        "generated folder `<prefix>_pin` whose `measure`, `control` and `control_dls` are "
        "renamed away at its compilation and replaced by C++: `measure` runs per arm "
        "`forwardKinematics(q, v, 0)`, `updateFramePlacement` (the hand), "
        "`computeJointJacobians` + `getFrameJacobian` (LOCAL_WORLD_ALIGNED) and "
        "`getFrameClassicalAcceleration` (J̇θ̇), then in Eigen p_bi, R_bi, s_bi, f_bi, the "
        "tip bias b_i and, at the wrist centre (found at load from Pinocchio's Jacobian), the "
        "inverses of J_i's 3 × 3 blocks and the manipulability |det A| |det C|, then the "
        "folder's own object-level `couple`; `control` the folder's `couple_control`, then "
        "per arm θ̈* = J_i⁻¹ D(l_i)ᵀ (w_p,i − b_i) by two 3 × 3 solves (the generated step's "
        "algebra; a 6 × 6 LU instead cost 1.6k instructions more per arm), `rnea(q, v, θ̈*)` "
        "and the Jacobian-transpose terms: τ_pm,i = rnea + J_biᵀ (m_x + n_r), "
        "τ_f,i = J_biᵀ y_f,i (`control_dls`: J_iᵀ (J_i J_iᵀ + λ² I)⁻¹ by Cholesky). So the "
        "object level, Ψ, the errors and the runtime are the generated step's code and only "
        "the per-arm part is Pinocchio's, called as a user of its C++ API would (the templates "
        "instantiated at the bench's flags in `libbench_pinstep.so`). Its torques are "
        "compared with the generated step's at every state (fresh controllers, the same "
        "inputs): " + _torque_checks(res, "pin") + " relative."
    )


def dynamics(res: dict) -> Iterator[str]:
    """## Per-arm dynamics: D + E and the inverse dynamics, generated against Pinocchio's code
    generation and library."""
    rows = [(k, v) for k, v in res["timing"]["variants"].items() if v["group"] == "dynamics"]
    if not rows:
        return
    pcg = res.get("pcg", {})
    ops = pcg.get("ops", {})
    checks = res["timing"]["checks"]
    de = best_variant(res, "dynamics", "E", "pcg_D")
    pid = median_ns(res, "pcg_ID")
    yield "## 2. Per-arm dynamics of the PUMA 560: D_i + E_i and the inverse dynamics"
    yield ""
    yield (
        "The same 256 states as the bundle; the accelerations of state k are state k + 1's "
        "velocities. `gen_*` and `pcg_*` are emitted by the same CasADi code generator, so "
        "they differ only in the expressions; `pinlib`/`pinhdr` are Pinocchio's library on "
        f"double. The generator's inverse dynamics today: {pcg.get('id_source', '-')}."
    )
    yield ""
    yield from table(
        "| variant | what | median µs | Ir / call | operations | ÷ Pinocchio-codegen D + E "
        "(fastest) | ÷ Pinocchio-codegen ID | largest difference (relative) |"
    )
    op_of = {"DE": "DE", "D_E": None, "ID": "ID"}
    for k, v in rows:
        side, kind = k.split("_", 1)
        n_ops = (ops.get(side) or {}).get(op_of.get(kind) or "", None)
        if kind == "D_E" and ops.get(side):
            n_ops = f"{ops[side]['D']} + {ops[side]['E']}"
        c = checks.get(f"dynamics_{k}", {})
        diff = (
            f"{max(c.get('D', 0), c.get('E', 0)):.0e}" if "D" in c else f"{c.get('tau', 0):.0e}"
        ) + (f" (vs {c['against']})" if c.get("against") and c["against"] != k else "")
        ir = (res.get("callgrind", {}).get(k) or {}).get("Ir")
        yield (
            f"| `{k}` | {v['what']} | {v['median_ns'] / 1e3:.3f} | "
            f"{'-' if not ir else f'{ir:,.0f}'} | {n_ops if n_ops is not None else '-'} | "
            f"{ratio(v['median_ns'], de[1] if de else None)} | {ratio(v['median_ns'], pid)} | "
            f"{diff} |"
        )
    yield ""
    if ops:
        g, p = ops.get("gen", {}), ops.get("pcg", {})
        yield (
            f"Operation counts (`operation_count`): D + E {g.get('DE')} generated against "
            f"{p.get('DE')} Pinocchio-codegen; inverse dynamics {g.get('ID')} against "
            f"{p.get('ID')} (`rnea`); bundle {g.get('bundle')} against {p.get('bundle')}."
        )
        yield ""


def step_table(res: dict) -> Iterator[str]:
    """The step against r for every contestant, warm and cold."""
    rs = res["rs"]
    yield (
        "Every contestant of the step, warm (consecutive calls, batches of at least one pass "
        "over the states) and cold (one call after evicting the caches); `pcg step` is the "
        "same runtime step with its per-arm quantities from Pinocchio-codegen kernels, `pin "
        "step` the same law with its per-arm part on Pinocchio's C++ API, `2p` "
        "and `sep` Pinocchio's r per-arm bundles by its fastest two-pass and the four-pass "
        "sequence (the fastest of its two builds); medians in µs."
    )
    yield ""
    yield from table(
        "| r | step | pcg step | pin step | 2p bundles | sep bundles | step ÷ pcg step | "
        "step ÷ pin step | step ÷ 2p | cold step | cold pcg step | cold pin step | cold 2p "
        "bundles | cold step ÷ pcg step | cold step ÷ pin step | cold step ÷ 2p | cold ÷ warm "
        "step |"
    )
    for r in rs:
        name = f"ring{r}_puma560"
        w = step_contestants(res, name, "step", "")
        c = step_contestants(res, name, "step_cold", "cold_")
        yield (
            f"| {r} | {_us(w['gen'])} | {_us(w['pcg'])} | {_us(w['pinapi'])} | "
            f"{_us(w['pin2p'])} | {_us(w['pinsep'])} | {ratio(w['gen'], w['pcg'])} | "
            f"{ratio(w['gen'], w['pinapi'])} | {ratio(w['gen'], w['pin2p'])} | "
            f"{_us(c['gen'])} | {_us(c['pcg'])} | {_us(c['pinapi'])} | {_us(c['pin2p'])} | "
            f"{ratio(c['gen'], c['pcg'])} | {ratio(c['gen'], c['pinapi'])} | "
            f"{ratio(c['gen'], c['pin2p'])} | {ratio(c['gen'], w['gen'])} |"
        )
    yield ""


def cache(res: dict) -> Iterator[str]:
    """## Cache simulation of the step, warm and cold, the generated and the composed step."""
    cache = res.get("cache", {})
    if not cache:
        return
    yield "## 5. Cache simulation of the step (callgrind --cache-sim=yes, per step)"
    yield ""
    desc = res.get("cache_model")
    yield (
        "Warm: consecutive steps; cold: the caches evicted before every step, as in the cold "
        "timing. `gen` is the generated step, `pcg` the step composed from Pinocchio-codegen "
        "kernels, `pin` the law with its per-arm part on Pinocchio's C++ API."
        + (f" Callgrind's cache model: {desc}." if desc else "")
    )
    yield ""
    yield from table(
        "| step | r | warm / cold | Ir | L1 instruction misses | L1 data read misses | L1 data "
        "write misses | last-level misses |"
    )

    def order(item):
        v = item[0]
        return (v.removeprefix("cold_")[:3], arm_count_of(v), v.startswith("cold_"))

    for v, c in sorted(cache.items(), key=order):
        cold = v.startswith("cold_")
        kind = v.removeprefix("cold_")[:3]
        yield (
            f"| {kind} | {arm_count_of(v)} | {'cold' if cold else 'warm'} | {c['Ir']:,.0f} | "
            f"{c.get('I1mr', 0):,.0f} | {c.get('D1mr', 0):,.0f} | {c.get('D1mw', 0):,.0f} | "
            f"{c.get('ILmr', 0) + c.get('DLmr', 0) + c.get('DLmw', 0):,.0f} |"
        )
    yield ""


def footprint(res: dict) -> Iterator[str]:
    """## The step's footprint: the code one ctrl_step reaches."""
    st = res.get("step_text", {})
    if not st:
        return
    yield "## 6. Footprint: the code one control step reaches (x86-64, gcc -O2)"
    yield ""
    yield (
        "The generated folder and the runtime compiled with `-ffunction-sections "
        "-fdata-sections`, linked with `--gc-sections` into a main that calls `ctrl_step`, "
        "less the same main without the call (`scaling.step_text_size`: `size`'s text, "
        "read-only data included; libm is shared, so its sin, cos, atan2 are not counted)."
    )
    yield ""
    groups = [g for g, _ in STEP_PARTS] + ["runtime", "constants", "other"]
    have = [g for g in groups if any(g in v.get("parts", {}) for v in st.values())]
    yield from table("| step | reachable text (B) | " + " | ".join(have) + " |")
    for name, v in st.items():
        cells = [f"{v.get('parts', {}).get(g, 0):,}" for g in have]
        yield f"| `{name}` | {v['step']:,} | " + " | ".join(cells) + " |"
    yield ""
    if have:
        yield (
            "The parts are the symbols' sizes (`nm`), grouped by the CasADi Function or typed "
            "wrapper they implement (`scaling.STEP_PARTS`); they leave out the unwinding "
            "tables and alignment that `size` counts."
        )
        yield ""
    first = next(iter(st.values()))
    if first.get("symbols"):
        yield (
            f"Largest symbols of `{next(iter(st))}`: "
            + ", ".join(f"{n} {b:,} B" for n, b, _ in first["symbols"][:8])
            + "."
        )
        yield ""


def _ir(res: dict, name: str) -> float | None:
    """Instructions per call from the plain callgrind runs, else from the cache-simulation
    runs (the composed step is measured only there)."""
    ir = callgrind_ir(res, name)
    if ir is None:
        c = res.get("cache", {}).get(name)
        ir = c.get("Ir") if c else None
    return ir


OBJECT_LEVEL = ("object_", "control_coupling", "relative_log", "exp_so3", "select3")
"""Profile entries of the step's object level (the Karcher mean, the object's terms, the
coupling, Ψ, the rotation errors): work of the law that neither step can leave out."""


TEXT_FLOOR = ("per-arm kernels", "object level", "runtime")
"""The parts of the step's text (``scaling.STEP_PARTS``) that every step runs and no structure
removes; the damped path, the generated glue and the constants are not among them."""


def floors(res: dict) -> dict:
    """Lower bounds on the r = 2 step's ratios, from this run's numbers.

    ``warm`` / ``cold``: the r generated per-arm bundles alone (``gen_bundles_<system>``: the
    per-arm quantities Pinocchio's bundles give, by the generator's code) over Pinocchio's
    two-pass bundles: what a step doing nothing else would reach. ``pcg``: with per-arm work
    a (ours) and b (the composed step's) beside a shared part S (the runtime's law, the
    object level), a / b ≤ t needs S' ≤ (t b − a) / (1 − t); S' is the largest shared part the
    target allows, S the measured one, ``object_level`` the part of S that is the law's
    object level in the generated step's profile. ``text``: the step's text parts and the
    bytes of those in ``TEXT_FLOOR``."""
    r2 = f"ring{min(res['rs'])}_puma560"
    out: dict = {}
    for group, pre in WARM_COLD:
        key = "cold" if pre else "warm"
        two = best_variant(res, group, f"_2p_bundles_{r2}", f"{pre}pin")
        own = median_ns(res, f"{pre}gen_bundles_{r2}")
        step = median_ns(res, f"{pre}gen_step_{r2}")
        if two and own and step:
            out[key] = {
                "bundles_ns": own,
                "pin2p_ns": two[1],
                "step_ns": step,
                "floor": own / two[1],
            }
    gen, pcg, bundle = (
        _ir(res, f"gen_step_{r2}"),
        _ir(res, f"pcg_step_{r2}"),
        _ir(res, "pcg_bundle"),
    )
    target = res["ratios"].get("step2_vs_pcg_step", {}).get("target")
    if gen and pcg and bundle and target:
        shared = pcg - 2 * bundle
        a, b = gen - shared, pcg - shared
        prof = (res.get("profile") or {}).get(f"gen_step_{r2}", [])
        obj = sum(e["Ir"] for e in prof if e["function"].startswith(OBJECT_LEVEL))
        out["pcg"] = {
            "gen_Ir": gen,
            "pcg_Ir": pcg,
            "bundles_Ir": 2 * bundle,
            "shared_Ir": shared,
            "allowed_Ir": (target * b - a) / (1 - target),
            "object_level_Ir": obj or None,
            "target": target,
        }
    parts = (res.get("step_text", {}).get(r2) or {}).get("parts", {})
    need = sum(parts.get(g, 0) for g in TEXT_FLOOR)
    if need:
        out["text"] = {"parts": parts, "floor_B": need}
    return out


def floor_analysis(res: dict, fl: dict) -> Iterator[str]:
    """Section 10's lower bounds (``fl``, from ``floors``) on the missed ratios of the r = 2
    step."""
    ra = res["ratios"]
    lines = []
    for key, tk in (("warm", "step2_vs_pin2p"), ("cold", "step2_vs_pin2p_cold")):
        f, t = fl.get(key), ra.get(tk, {})
        if not f or t.get("met") is not False:
            continue
        room = t["target"] * f["pin2p_ns"] - f["bundles_ns"]
        rest = _us(f["step_ns"] - f["bundles_ns"])
        lines.append(
            f"- **{key}**: the two generated per-arm bundles alone take {_us(f['bundles_ns'])} "
            f"µs, **{f['floor']:.3f} ×** Pinocchio's two two-pass bundles "
            f"({_us(f['pin2p_ns'])} µs; target {t['target']}). "
            + (
                f"A step at the target would have {_us(room)} µs for everything else the law "
                f"does, which takes {rest} µs here."
                if room > 0
                else f"They alone exceed the target by {_us(-room)} µs, so no step of this "
                f"law reaches it (the rest of the law takes {rest} µs here)."
            )
        )
    p = fl.get("pcg")
    if p and ra.get("step2_vs_pcg_step", {}).get("met") is False:
        obj = p["object_level_Ir"]
        lines.append(
            f"- **against the composed step** (target {p['target']}, both steps run the same "
            f"runtime and object level): at the measured per-arm costs the shared part would "
            f"have to fall from {p['shared_Ir']:,.0f} to at most "
            f"{max(p['allowed_Ir'], 0):,.0f} instructions"
            + (
                f", while the law's object level alone (the Karcher mean, the object's terms, "
                f"the coupling, Ψ, the rotation errors) takes {obj:,.0f} in the generated "
                "step's profile"
                if obj
                else ""
            )
            + "."
        )
    if lines:
        yield "### Lower bounds: what the per-arm quantities alone cost"
        yield ""
        yield (
            "`gen_bundles` runs, per step, only the r generated per-arm bundles (the "
            "quantities Pinocchio's bundles give, by the generator's code), warm and cold "
            "like the step; the composed step's bound uses the instruction counts below."
        )
        yield ""
        yield from lines
        yield ""


def missed_analysis(res: dict) -> Iterator[str]:
    """Section 10's account of issue 15's missed targets, from this run's numbers: the lower
    bounds, what the step and its contestants share, the per-arm dynamics, the footprint."""
    ra = res["ratios"]
    missed = {k for k, v in ra.items() if v["met"] is False}
    fl = floors(res)
    yield from floor_analysis(res, fl)
    pc = fl.get("pcg")
    if missed & {"step2_vs_pcg_step", "step2_vs_pcg_step_cold"} and pc:
        gen, pcg, shared = pc["gen_Ir"], pc["pcg_Ir"], pc["shared_Ir"]
        yield "### The step against the step composed from Pinocchio-codegen kernels"
        yield ""
        yield (
            f"In instructions (callgrind, warm): the generated step {gen:,.0f} Ir, the composed "
            f"step {pcg:,.0f} ({gen / pcg:.2f} ×), of which its two Pinocchio-codegen bundles "
            f"{pc['bundles_Ir']:,.0f}. The rest, {shared:,.0f} Ir, is what the two steps share "
            "(the runtime's law, the object level, the per-arm algebra after the kernels): even "
            f"with per-arm kernels that cost nothing the generated step would be "
            f"{shared / pcg:.2f} × the composed one, so the 0.5 target needs the shared part "
            "smaller, not only faster per-arm kernels. The step already runs one inverse "
            "dynamics per arm at the commanded acceleration (no D, E or products with D); what "
            "is left of the shared part is the runtime's own work (parameter checks every "
            "step, errors, Ψ, the rotation exponential) and the object level (section 10's "
            "profile below)."
        )
        yield ""
    if missed & {"ID_vs_pcg_DE", "ops_ID"}:
        ops = res.get("pcg", {}).get("ops", {})
        g, p = ops.get("gen", {}), ops.get("pcg", {})
        yield "### Per-arm dynamics"
        yield ""
        yield (
            f"D + E: {g.get('DE')} operations generated against {p.get('DE')} for Pinocchio's "
            "crba + nonLinearEffects on SX; both are recursive derivations shared by CSE, so "
            "they are at parity, and the 0.6 target needs a cheaper quantity rather than a "
            f"cheaper D + E. That quantity is the inverse dynamics, "
            f"{res['pcg'].get('id_source')}: {g.get('ID')} operations against {p.get('ID')} "
            "for Pinocchio's rnea on SX (a recursive Newton–Euler on symbols with the DH zeros "
            "and ±1 folded and exact axis rotations), which the step runs in place of D and E."
        )
        yield ""
    if "step_text_2" in missed:
        yield "### Footprint"
        yield ""
        tf = fl.get("text", {})
        parts, need = tf.get("parts", {}), tf.get("floor_B", 0)
        text = (
            f"The r = 2 step reaches {ra['step_text_2']['value']:.0f} kB of x86-64 code and "
            "constants at -O2 (section 6), more than the 32 kB L1 instruction cache that "
            "callgrind models, which is why even the warm step misses the instruction cache "
            "on every call (section 5) and the cold step pays for refetching it."
        )
        if need:
            text += (
                " The code that every step runs and no structure removes, the per-arm "
                f"kernels ({parts.get('per-arm kernels', 0) / 1e3:.1f} kB of straight-line "
                "code, once per arm type), the object level "
                f"({parts.get('object level', 0) / 1e3:.1f} kB) and the runtime's law "
                f"({parts.get('runtime', 0) / 1e3:.1f} kB), is {need / 1e3:.1f} kB by itself: "
                f"with the damped path ({parts.get('damped path', 0) / 1e3:.1f} kB, run only "
                "near a singularity), the generated glue and the constants all removed, the "
                f"target of {ra['step_text_2']['target']} kB would still "
                + ("be missed." if need / 1e3 > ra["step_text_2"]["target"] else "be in reach.")
            )
        text += (
            " Tried and rejected (CHANGELOG): the damped solve as CasADi loop code (as large, "
            "30 % slower), the kinematics in the base frame (larger), CasADi's `avoid_stack` "
            "(the work vector in place of locals: 70 kB)."
        )
        yield text
        yield ""
