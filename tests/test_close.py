"""``multiarm close``: partial system files closed by solving the homes (or moving the bases)
and written back.

The written files are checked with Pinocchio's forward kinematics of the arms built without
the generator's arm conversion and without its numpy kinematics (``helpers.fk_of``: the PUMA
560 from its DH table, URDF arms from Pinocchio's model of the whole URDF), bases, grasps and
the object pose read from the written TOML text through ``pinocchio.rpy``; the homes'
conditioning with Pinocchio's Jacobian. The examples are the two systems of issue 13 that no
preset covers (``examples/systems``); the committed closed files are regenerated and compared.
"""

from __future__ import annotations

import re
import shutil
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from generator.cli import main
from generator.description import closure, spatial
from generator.description.fields import DescriptionError
from generator.description.system import load_partial_system, load_system
from generator.description.system_file import HEADER

from helpers import DELETE, ROOT, edited, fk_of, pose_rpy, write_toml

EXAMPLES = ROOT / "examples"
SYSTEMS = ("ur5_pair_box", "ur5_panda_plate", "xarm7_pair_box")
HAND_TOL = 1e-9
"""Object-pose agreement (m / rad) of the written file under Pinocchio's kinematics: the solver
stops at 1e-12 and the file rounds angles to 1e-10 deg (2e-12 rad, 2e-12 m at 1 m reach) and
lengths to 1e-12 m; 1e-9 is far above both and 1e-3 of the loader's closure tolerance."""


def dual_puma() -> dict:
    text = (resources.files("generator.presets.systems") / "dual_puma560_rod.toml").read_text()
    return tomllib.loads(text)


def close(capsys, *args) -> tuple[int, str, str]:
    """``multiarm close ARGS`` in process: exit status, stdout, stderr."""
    rc = main(["close", *map(str, args)])
    out, err = capsys.readouterr()
    return rc, out, err


def examples(tmp_path: Path) -> Path:
    """A copy of examples/ (systems next to the arm files they name); its systems folder."""
    shutil.copytree(EXAMPLES, tmp_path / "examples")
    return tmp_path / "examples" / "systems"


def pose(table: dict) -> np.ndarray:
    return pose_rpy(table.get("rpy", [0, 0, 0]), table.get("xyz", [0, 0, 0]))


def object_poses(data: dict) -> list[np.ndarray]:
    """base · FK(home) · grasp of each arm of a file's tables, by Pinocchio."""
    out = []
    for row in data["arms"]:
        fk = fk_of(Path(row["arm"]).stem)  # a preset name, or an arm file named after its arm
        out.append(pose(row["base"]) @ fk(np.radians(row["home"])) @ pose(row["grasp"]))
    return out


def assert_closed_by_pinocchio(path: Path, solved_homes: bool = True) -> dict:
    """Every arm of the written file puts the object at [object] pose (or where arm 0 does),
    within HAND_TOL; solved homes are inside the URDF's limits and regular by Pinocchio's
    Jacobian (σ_min / σ_max ≥ closure.MIN_CONDITIONING)."""
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    poses = object_poses(data)
    target = pose(data["object"]["pose"]) if "pose" in data["object"] else poses[0]
    for k, T in enumerate(poses):
        dp = np.linalg.norm(T[:3, 3] - target[:3, 3])
        dr = np.linalg.norm(pin.log3(target[:3, :3].T @ T[:3, :3]))
        assert dp < HAND_TOL and dr < HAND_TOL, (path.name, k, dp, dr)
    if solved_homes:
        for row in data["arms"]:
            fk, q = fk_of(Path(row["arm"]).stem), np.radians(row["home"])
            sv = np.linalg.svd(fk.jacobian(q), compute_uv=False)
            assert sv[-1] / sv[0] >= closure.MIN_CONDITIONING, (row["arm"], sv)
            for v, (lo, hi) in zip(q, getattr(fk, "limits", []), strict=False):
                assert lo + np.radians(10) <= v <= hi - np.radians(10), (row["arm"], q)
    return data


def assert_same_keys(before: dict, after: dict, changed: set[str], where: str = "") -> None:
    """Every key of ``before`` is in ``after`` with the same value, in the same order among
    plain values and among tables, except the keys in ``changed`` (anywhere)."""
    for key, value in before.items():
        assert key in after, f"{where}{key} lost"
        if key in changed:
            continue
        if isinstance(value, dict):
            assert_same_keys(value, after[key], changed, f"{where}{key}.")
        elif isinstance(value, list) and value and isinstance(value[0], dict):
            for k, (a, b) in enumerate(zip(value, after[key], strict=True)):
                assert_same_keys(a, b, changed, f"{where}{key}[{k}].")
        else:
            assert after[key] == value and type(after[key]) is type(value), f"{where}{key}"
    # TOML writes a table's plain values before its tables (and arrays of tables).
    for tables in (True, False):
        keep = [k for k in before if _is_table(before[k]) == tables]
        assert [k for k in after if k in keep] == keep, f"{where}: key order changed"


def _is_table(value) -> bool:
    return isinstance(value, dict) or (
        isinstance(value, list) and bool(value) and isinstance(value[0], dict)
    )


def logical_header(text: str) -> list[str]:
    """The header's lines unwrapped, residual figures masked (their last digits are those of
    the floating-point rounding, which may differ between machines)."""
    lines: list[str] = []
    for line in text.splitlines():
        if not line.startswith(HEADER):
            break
        part = line[len(HEADER) :]
        if part.startswith("  "):
            lines[-1] += " " + part.strip()
        else:
            lines.append(part)
    return [re.sub(r"residual [0-9.e+-]+ mm, [0-9.e+-]+ deg", "residual R", x) for x in lines]


# --------------------------------------------------------------------------------------------
# The example systems


@pytest.mark.parametrize("name", SYSTEMS)
def test_example_closes_and_matches_the_committed_file(tmp_path, capsys, name):
    folder = examples(tmp_path)
    partial, out = folder / f"{name}.toml", folder / f"{name}.closed.toml"
    out.unlink()
    rc, stdout, err = close(capsys, partial, "--seed", 0)
    assert rc == 0, err
    assert f"wrote {out}" in stdout
    system = load_system(out)
    assert system.r == 2
    data = assert_closed_by_pinocchio(out)
    assert_same_keys(tomllib.loads(partial.read_text(encoding="utf-8")), data, {"home"})
    # Reproducible (seeded): the committed file, up to the residuals' rounding noise.
    committed = (EXAMPLES / "systems" / f"{name}.closed.toml").read_text(encoding="utf-8")
    text = out.read_text(encoding="utf-8")
    assert logical_header(text) == logical_header(committed)
    assert text.split("\nname = ", 1)[1] == committed.split("\nname = ", 1)[1]
    # The partial file's own comments follow the header.
    assert partial.read_text(encoding="utf-8").splitlines()[0] in text.splitlines()


@pytest.mark.parametrize("name", SYSTEMS)
def test_committed_closed_example_passes_check(capsys, name):
    path = EXAMPLES / "systems" / f"{name}.closed.toml"
    assert_closed_by_pinocchio(path)
    rc = main(["check", str(path), "--samples", "2"])
    out, err = capsys.readouterr()
    assert rc == 0, out + err
    assert "ok" in out and "FAIL" not in out


def test_arm_files_stay_found_from_another_folder(tmp_path, capsys):
    """Arm file paths are relative to the system file: written elsewhere, they are rewritten
    (and the header says so); nothing else changes."""
    partial = examples(tmp_path) / "ur5_pair_box.toml"
    out = tmp_path / "elsewhere" / "deeper" / "box.toml"
    rc, _, err = close(capsys, partial, "-o", out)
    assert rc == 0, err
    data = assert_closed_by_pinocchio(out)
    assert [row["arm"] for row in data["arms"]] == ["../../examples/arms/ur5.toml"] * 2
    assert_same_keys(tomllib.loads(partial.read_text(encoding="utf-8")), data, {"home", "arm"})
    assert "arms[0].arm, arms[1].arm rewritten" in " ".join(logical_header(out.read_text()))
    assert load_system(out).r == 2


# --------------------------------------------------------------------------------------------
# The paper's dual PUMA, homes removed


def test_dual_puma_without_homes(tmp_path, capsys):
    data = edited(
        dual_puma(),
        ("arms.0.home", DELETE),
        ("arms.1.home", DELETE),
        # Σ0 is at the rod's centre at home, aligned with Σa (the preset's comments).
        ("object.pose", {"xyz": [0, 0, 0], "rpy": [0, 0, 0]}),
        ("description", "the paper's rod, homes left to multiarm close"),
        ("object.com", [0.01, 0, 0]),
    )
    partial = write_toml(tmp_path, data, "dual.toml")
    with pytest.raises(DescriptionError, match=r"arms\[0\]\.home: missing required key"):
        load_system(partial)
    rc, stdout, err = close(capsys, partial, "-o", tmp_path / "out" / "dual.closed.toml")
    assert rc == 0, err
    out = tmp_path / "out" / "dual.closed.toml"
    load_system(out)
    written = assert_closed_by_pinocchio(out)
    assert_same_keys(data, written, {"home"})
    assert written["description"] == data["description"]


# --------------------------------------------------------------------------------------------
# --place-bases


def test_place_bases_keeps_the_homes_and_moves_the_bases(tmp_path, capsys):
    other = [10, 40, -170, 5, 50, 10]  # a regular posture, not the preset's
    data = edited(
        dual_puma(),
        ("arms.1.home", other),
        ("arms.1.base", {"xyz": [1.0, 0.1, 0.3], "rpy": [0, 0, 170]}),
    )
    partial = write_toml(tmp_path, data, "moved.toml")
    with pytest.raises(DescriptionError, match="do not close"):
        load_system(partial)
    assert load_partial_system(partial).system.object_pose is None  # arm 0 fixes the object
    rc, stdout, err = close(capsys, partial, "--place-bases")
    assert rc == 0, err
    out = tmp_path / "moved.closed.toml"
    written = assert_closed_by_pinocchio(out, solved_homes=False)
    assert_same_keys(data, written, {"base"})
    assert written["arms"][0]["base"] == data["arms"][0]["base"]  # arm 0 kept, as written
    assert written["arms"][1]["home"] == other
    assert written["arms"][1]["base"] != data["arms"][1]["base"]
    assert "--place-bases" in out.read_text(encoding="utf-8").splitlines()[0]


def test_place_bases_to_the_given_object_pose(tmp_path, capsys):
    target = {"xyz": [0.2, -0.1, 0.05], "rpy": [0, 0, 20]}
    partial = write_toml(tmp_path, edited(dual_puma(), ("object.pose", target)), "posed.toml")
    rc, _, err = close(capsys, partial, "--place-bases")
    assert rc == 0, err
    written = assert_closed_by_pinocchio(tmp_path / "posed.closed.toml", solved_homes=False)
    for T in object_poses(written):
        assert np.abs(T - pose(target)).max() < HAND_TOL


def test_place_bases_needs_every_home(tmp_path, capsys):
    partial = write_toml(tmp_path, edited(dual_puma(), ("arms.1.home", DELETE)), "nohome.toml")
    rc, stdout, err = close(capsys, partial, "--place-bases")
    assert rc == 2 and stdout == ""
    assert err.count("\n") == 1 and "arms[1].home: missing" in err


# --------------------------------------------------------------------------------------------
# Errors: one line, exit 2, no file


def test_unreachable_grasp_names_the_arm_and_the_reach(tmp_path, capsys):
    folder = examples(tmp_path)
    data = tomllib.loads((folder / "ur5_pair_box.toml").read_text(encoding="utf-8"))
    # Arm 1 1.6 m from the box's centre: its flange would be 1.35 m from the base.
    data = edited(data, ("arms.1.base.xyz", [1.6, 0, 0]))
    partial = write_toml(folder, data, "far.toml")
    rc, stdout, err = close(capsys, partial)
    assert rc == 2 and stdout == ""
    assert err.count("\n") == 1, err
    line = err.strip()
    assert line.startswith("multiarm: error: ") and "arms[1].grasp" in line
    assert "arm 1 (ur5) cannot reach its grasp" in line
    m = re.search(r"residual ([0-9.]+) mm, ([0-9.]+) deg", line)
    assert m and float(m[1]) > 100, line
    m = re.search(r"([0-9.]+) m from the shoulder, beyond its maximum reach of ([0-9.]+) m", line)
    # Pinocchio's URDF model: the flange target is ~1.35 m from the base, the shoulder 0.089 m
    # above it; the UR5 reaches ~0.95 m from the shoulder to tool0.
    assert m and float(m[1]) == pytest.approx(np.hypot(1.35, 0.45 - 0.089159), abs=1e-3)
    assert 0.9 < float(m[2]) < 1.0
    assert not (folder / "far.closed.toml").exists()


def test_grasp_within_reach_but_not_within_the_limits(tmp_path, capsys):
    """The plate 0.2 m lower: the Panda cannot hold its hand level there (the example's
    comment), though the point is within its reach."""
    folder = examples(tmp_path)
    data = tomllib.loads((folder / "ur5_panda_plate.toml").read_text(encoding="utf-8"))
    partial = write_toml(folder, edited(data, ("object.pose.xyz", [0, 0, 0.4])), "low.toml")
    rc, _, err = close(capsys, partial)
    assert rc == 2 and err.count("\n") == 1, err
    assert "arm 1 (panda) cannot reach its grasp" in err and "within its maximum reach" in err


def test_solving_homes_needs_the_object_pose(tmp_path, capsys):
    partial = write_toml(tmp_path, edited(dual_puma(), ("arms.0.home", DELETE)), "nopose.toml")
    rc, _, err = close(capsys, partial)
    assert rc == 2 and err.count("\n") == 1 and "object.pose: missing" in err


# --------------------------------------------------------------------------------------------
# The loaders


def test_partial_loader_validates_everything_but_closure(tmp_path):
    data = edited(dual_puma(), ("arms.1.home", DELETE), ("arms.0.grasp.xyz", [0, 0, 0.5]))
    partial = load_partial_system(write_toml(tmp_path, data, "open.toml"))
    assert partial.given_home == (True, False)
    bad = edited(data, ("object.mass", -1.0))
    with pytest.raises(DescriptionError, match=r"object\.mass: must be positive"):
        load_partial_system(write_toml(tmp_path, bad, "bad.toml"))
    bad = edited(data, ("arms.0.home", [0, 30, -180, 0, 60, 999]))
    with pytest.raises(DescriptionError, match=r"arms\[0\]\.home\[5\]: outside the joint limits"):
        load_partial_system(write_toml(tmp_path, bad, "bad.toml"))


def test_loader_checks_the_object_pose(tmp_path):
    """A closed file whose [object] pose is 1 mm off is refused: the grasps must close at it."""
    ok = edited(dual_puma(), ("object.pose", {"xyz": [0, 0, 0]}))
    load_system(write_toml(tmp_path, ok, "ok.toml"))
    off = edited(dual_puma(), ("object.pose", {"xyz": [0.001, 0, 0]}))
    with pytest.raises(DescriptionError, match=r"arms\[0\]\.grasp: .*where object\.pose puts it"):
        load_system(write_toml(tmp_path, off, "off.toml"))


def test_rotation_helpers_against_pinocchio():
    rng = np.random.default_rng(3)
    for angle in (0.0, 1e-9, 0.4, 1.6, 3.0, np.pi - 1e-9, np.pi):
        axis = rng.standard_normal(3)
        R = pin.exp3(axis / np.linalg.norm(axis) * angle)
        # Both give a rotation vector of angle ≤ π; at π either sign is the same rotation.
        np.testing.assert_allclose(pin.exp3(spatial.rotation_vector(R)), R, atol=1e-12)
        if angle < 3.1:
            np.testing.assert_allclose(spatial.rotation_vector(R), pin.log3(R), atol=1e-12)
        rpy = spatial.matrix_rpy(R)
        np.testing.assert_allclose(pin.rpy.rpyToMatrix(rpy), R, atol=1e-12)
    gimbal = pin.rpy.rpyToMatrix(0.3, np.pi / 2, -0.4)
    np.testing.assert_allclose(pin.rpy.rpyToMatrix(spatial.matrix_rpy(gimbal)), gimbal, atol=1e-12)


def test_close_never_replaces_what_it_did_not_write(tmp_path, capsys):
    """-o onto the partial file itself, or onto a file without the ``# multiarm close:``
    header, is refused (exit 2, the file untouched) unless --force; its own output is
    replaced; a write that fails (a full disk) leaves the old file whole (issue 27)."""
    partial = examples(tmp_path) / "ur5_pair_box.toml"
    original = partial.read_bytes()
    rc, _, err = close(capsys, partial, "-o", partial)
    assert rc == 2 and "is the partial system it reads" in err and partial.read_bytes() == original
    mine = partial.with_name("mine.toml")
    mine.write_text("a user's notes\n", encoding="utf-8")
    rc, _, err = close(capsys, partial, "-o", mine)
    assert rc == 2 and "was not written by multiarm close" in err and "--force" in err
    assert mine.read_text(encoding="utf-8") == "a user's notes\n"
    assert close(capsys, partial, "-o", mine, "--force")[0] == 0
    assert mine.read_text(encoding="utf-8").startswith(HEADER)
    assert close(capsys, partial, "-o", mine)[0] == 0  # its own file: replaced

    closed = mine.read_bytes()

    def disk_full(src, dst):
        raise OSError(28, "No space left on device")

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr("os.replace", disk_full)  # files.replace_atomically's last step
        rc, _, err = close(capsys, partial, "-o", mine, "--seed", "3")
    assert (
        rc == 2
        and err.strip() == f"multiarm close: error: cannot write {mine}: No space left on device"
    )
    assert mine.read_bytes() == closed
    assert not [p for p in mine.parent.iterdir() if p.name.endswith(".tmp")]


def test_coincident_bases_are_warned_about(tmp_path, capsys):
    """Two arms on one base (a copied base): ``close`` (and ``check``) say so on stderr, naming
    the arms, before anything else they report."""
    data = dual_puma()
    data = edited(
        data,
        ("arms.1.base", dict(data["arms"][0]["base"])),
        ("arms.0.home", DELETE),
        ("arms.1.home", DELETE),
        ("object.pose", {"xyz": [0, 0, 0], "rpy": [0, 0, 0]}),
    )
    partial = write_toml(tmp_path, data, "same_base.toml")
    out = tmp_path / "same_base.closed.toml"
    rc, _, err = close(capsys, partial, "-o", out)
    assert "multiarm close: warning: arms[0] and arms[1] have bases 0 mm apart" in err
    assert rc == 2 and "cannot reach its grasp" in err  # the warning comes first, then why
    # check warns from the same function, on a closed system whose bases coincide
    import dataclasses

    from generator.description.system import base_warnings

    system = load_system("dual_puma560_rod")
    assert base_warnings(system) == []
    moved = dataclasses.replace(system.arms[1], base=system.arms[0].base.copy())
    lines = base_warnings(dataclasses.replace(system, arms=(system.arms[0], moved)))
    assert len(lines) == 1 and "arms[0] and arms[1] have bases 0 mm apart" in lines[0]
    # overlapping, not coincident (issue 27: two bases 100 mm apart closed without a word)
    for gap, warned in ((0.1, True), (0.25, False)):
        base = system.arms[0].base.copy()
        base[:3, 3] += [0.0, gap, 0.0]
        near = dataclasses.replace(system.arms[1], base=base)
        lines = base_warnings(dataclasses.replace(system, arms=(system.arms[0], near)))
        assert bool(lines) == warned and (not warned or "bases overlap" in lines[0]), lines


def test_guessed_homes_without_an_object_pose_infer_it(tmp_path, capsys):
    """Guessed homes and no ``[object] pose`` (issue 28: refused, "needs the object pose"):
    close infers the pose as the mean of those the homes imply, says so in the header, writes
    it, and solves every home onto it; the file's arrays are on one line each."""
    data = dual_puma()
    data = edited(
        data,
        ("arms.0.home", [2, 28, -178, 1, 58, 0]),
        ("arms.1.home", [-1, 31, -181, 0, 61, 2]),
    )
    assert "pose" not in data["object"]
    partial = write_toml(tmp_path, data, "guessed.toml")
    out = tmp_path / "guessed.closed.toml"
    rc, _, err = close(capsys, partial, "-o", out)
    assert rc == 0, err
    text = out.read_text(encoding="utf-8")
    header = " ".join(line.removeprefix("# multiarm close:").strip() for line in text.splitlines())
    assert "[object] pose inferred from the guessed homes" in header
    written = assert_closed_by_pinocchio(out)
    pose = written["object"]["pose"]
    assert abs(pose["xyz"][2]) < 0.1 and abs(pose["rpy"][2]) < 5.0, pose  # near the guesses
    assert "home = [" in text and not re.search(r"^\s+-?[0-9.e+-]+,$", text, re.M)


def test_min_conditioning_and_the_base_move_that_helps(tmp_path, capsys):
    """``--min-conditioning`` sets the criterion (issue 28: no option); a grasp that cannot meet
    it is refused with the base move that raises the conditioning most, and that move does."""
    data = edited(dual_puma(), ("arms.0.home", DELETE), ("arms.1.home", DELETE))
    data["object"]["pose"] = {"xyz": [0, 0, 0], "rpy": [0, 0, 0]}
    partial = write_toml(tmp_path, data, "strict.toml")
    rc, _, err = close(capsys, partial, "-o", tmp_path / "s.toml", "--min-conditioning", "0.3")
    assert rc == 2 and "(needs >= 0.3)" in err, err
    m = re.search(
        r"has sigma_min/sigma_max ([0-9.]+) .*moving its base ([+-][0-9.]+) cm along "
        r"([xyz]) \(Σ0\) raises it to ([0-9.]+)",
        err,
    )
    assert m, err
    before, step, axis, after = float(m[1]), float(m[2]) / 100, "xyz".index(m[3]), float(m[4])
    assert after > before
    k = int(re.search(r"arms\[(\d)\]\.grasp", err)[1])
    data["arms"][k]["base"]["xyz"][axis] += step
    moved = load_partial_system(write_toml(tmp_path, data, "moved.toml"))
    solved = closure.solve_homes(moved)[k]  # the default criterion: it closes
    assert solved.conditioning >= after - 0.0005  # as the hint said (printed to 3 digits)
