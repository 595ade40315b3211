"""The split step, one board per arm (runtime_c ``board_*``, docs/model.md#one-board-per-arm):
r processes, each running only its arm's part and exchanging only ``<prefix>_msg_up``
datagrams, against the single-board ``ctrl_step`` on the inputs of a closed-loop simulation
(``runtime_c/tests/split_boards.c`` does the processes and sockets).

The inputs are recorded from ``generator.simulation.simulate`` (the ``press`` experiment on the
ideal Pinocchio plant, about 1000 control steps of 7 ms): every ``ctrl_step`` call's theta,
dtheta, f_h, references and R_e, and the controller's bytes just before its first step (its
parameters as the simulation set them, tare and payload included)."""

from __future__ import annotations

import ctypes
import dataclasses
import json
import subprocess

import numpy as np
import pytest

from generator import resources
from generator.codegen import runtime_binding as rb
from generator.description.system import load_system
from generator.simulation.control.gain_rule import default_gains
from generator.simulation.experiments.closed_loop import simulate

from helpers import STRICT_C, needs_gcc

RUNTIME = resources.runtime_dir()
STEPS = 1000
SYSTEMS = ("dual_puma560_rod", "triple_puma560_plate", "quad_puma560_plate")
STRICT = [*STRICT_C, "-Wconversion", "-Wshadow"]


def _record(system_name: str, monkeypatch) -> tuple[object, bytes, np.ndarray, np.ndarray]:
    """(folder, controller bytes, per-step inputs (K, REC), the simulation's torques (K, n))."""
    calls: dict[int, list] = {}
    snapshot: dict[int, bytes] = {}
    original = rb.Controller.step

    def step(self, theta, dtheta, f_h, z_d, u_d, du_d, h_d):
        key = id(self)
        if key not in snapshot:
            snapshot[key] = ctypes.string_at(ctypes.addressof(self._c), ctypes.sizeof(self._c))
        out = original(self, theta, dtheta, f_h, z_d, u_d, du_d, h_d)
        rec = [theta, dtheta, f_h, z_d, u_d, du_d, h_d, np.asarray(self.R_e).ravel(order="F")]
        calls.setdefault(key, []).append((np.concatenate([np.ravel(x) for x in rec]), out["tau"]))
        return out

    monkeypatch.setattr(rb.Controller, "step", step)
    system = load_system(system_name)
    # the pose integral on (K_iz = 2 s⁻¹ K_p) on the dual PUMA: each board integrates the same
    # object error, so the split step carries it too
    gains = None
    if system_name == "dual_puma560_rod":
        g = default_gains("press", None, system)
        gains = dataclasses.replace(g, ki_z=tuple(2.0 * k for k in g.kp))
    # friction compensation off: the split step has none (a board with it faults, test_friction.c)
    _, ctrl = simulate(system, "press", gains, duration=(STEPS + 5) * 0.007, friction="none")
    if gains is not None:
        assert np.any(np.asarray(ctrl.ctrl.z_integral) != 0.0)
    assert ctrl.faults == 0
    rows = calls[id(ctrl.ctrl)][:STEPS]
    assert len(rows) == STEPS
    return (
        ctrl.generated,
        snapshot[id(ctrl.ctrl)],
        np.array([r[0] for r in rows]),
        np.array([r[1] for r in rows]),
    )


def _driver(folder, tmp_path) -> str:
    manifest = json.loads((folder / "manifest.json").read_text())
    prefix = manifest["prefix"]
    exe = tmp_path / "split_boards"
    subprocess.run(
        [
            "gcc",
            *STRICT,
            "-O2",
            f"-I{folder}",
            f"-I{RUNTIME / 'include'}",
            f"-DMULTIARM_PREFIX={prefix}",
            f"-DMULTIARM_PREFIX_UPPER={prefix.upper()}",
            f'-DMULTIARM_MODEL_HEADER="{prefix}.h"',
            str(RUNTIME / "tests" / "split_boards.c"),
            *[str(s) for s in resources.runtime_sources(RUNTIME)],
            str(folder / f"{prefix}.c"),
            "-lm",
            "-o",
            str(exe),
        ],
        check=True,
        capture_output=True,
        text=True,
    )
    return str(exe)


def _run(exe, tmp_path, params, steps, r, n, drop_step=-1, drop_arm=-1, mode=0) -> dict:
    (tmp_path / "params.bin").write_bytes(params)
    (tmp_path / "steps.bin").write_bytes(np.ascontiguousarray(steps, dtype=np.float64).tobytes())
    out = tmp_path / "out.bin"
    proc = subprocess.run(
        [
            exe,
            tmp_path / "params.bin",
            tmp_path / "steps.bin",
            out,
            str(len(steps)),
            str(drop_step),
            str(drop_arm),
            str(mode),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    data = np.fromfile(out, dtype=np.float64)
    k = len(steps)
    parts = np.split(data, np.cumsum([k * n, k * n, k * r, k * r, n]))
    return {
        "single": parts[0].reshape(k, n),
        "split": parts[1].reshape(k, n),
        "fault": parts[2].reshape(k, r).astype(int),
        "status": parts[3].reshape(k, r).astype(int),
        "hold": parts[4],
        "z_c": parts[5],
        "stdout": proc.stdout,
    }


@needs_gcc
@pytest.mark.parametrize("system_name", SYSTEMS)
def test_split_equals_single_board_bit_for_bit(system_name, monkeypatch, tmp_path):
    folder, params, steps, tau_sim = _record(system_name, monkeypatch)
    system = load_system(system_name)
    r, n = system.r, system.n
    exe = _driver(folder, tmp_path)
    res = _run(exe, tmp_path, params, steps, r, n)
    # the replay is the simulation's loop (the same C, gcc -O2 both: the same bits)
    assert np.array_equal(res["single"], tau_sim)
    assert np.all(res["fault"] == 0)
    # bit for bit: the split torques are the single board's, every step, every joint
    assert res["split"].tobytes() == res["single"].tobytes()
    assert np.ptp(res["single"]) > 1.0  # a loop that moves, not a constant
    assert "msg_up 208 bytes" in res["stdout"]  # 8-byte header + 25 doubles

    # one board's message not delivered (its slot empty), then delivered stale (last step's)
    d = STEPS // 2
    for arm, mode in ((r - 1, 1), (0, 2)):
        res = _run(exe, tmp_path, params, steps, r, n, drop_step=d, drop_arm=arm, mode=mode)
        assert res["split"][:d].tobytes() == res["single"][:d].tobytes()
        others = [k for k in range(r) if k != arm]
        # the receivers latch FAULT_LINK in the step; the sender, which received every
        # message, latches FAULT_PEER from their flags in the next
        assert np.all(res["fault"][d, others] == rb.FAULT_LINK)
        assert res["fault"][d, arm] == 0
        assert np.all(res["fault"][d + 1 :, arm] == rb.FAULT_PEER)
        assert np.all(res["fault"][d + 1 :, others] == rb.FAULT_LINK)
        held = res["status"][d:, others] & rb.HOLD
        assert np.all(held) and np.all(res["status"][d + 1 :, arm] & rb.HOLD)
        # the safe output: ctrl_step's gravity hold, but from each arm alone (R_a taken as its
        # R_bi). They differ only by the state's closure error |log(R_bi R_a^T)|, of first
        # order: the hold carries the object's weight through R_a, so a rotation by an angle
        # e moves it by at most ~ e times its size; 100 e bounds that with margin.
        closure = max(
            float(np.linalg.norm(res["z_c"][6 * k + 9 : 6 * k + 12])) for k in range(r - 1)
        )
        scale = np.max(np.abs(res["hold"]))
        for k in others:
            sl = system.slices[k]
            err = np.max(np.abs(res["split"][d, sl] - res["hold"][sl])) / scale
            assert err <= 100 * closure + 1e-12, (k, err, closure)
