"""``multiarm generate --friction/--rotors`` and the manifest's record of what a folder was
generated from (``inputs``, ``model_options``, ``description_sha256``; issue 13 item 4).

* The options reach the compiled C: with ``--friction smooth`` the per-arm bias equals
  ``SymbolicArm`` (and Pinocchio) with smooth friction, with ``--no-rotors`` the mass matrix
  equals ``ArmReference(arm, rotors=False)``; both differ from the default folder.
* Every input file is hashed: editing an arm file (a link mass) or a URDF changes its entry
  and ``description_sha256``; a copy of the same files elsewhere gives the same manifest (paths
  are relative to the system file, presets by name).
"""

from __future__ import annotations

import hashlib
import json
import re
import shutil
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from generator.cli import main
from generator.codegen import binding
from generator.codegen import emit as codegen
from generator.description.system import load_system
from generator.description.urdf import example_robot_data_root
from generator.model.accuracy import relative_error, worse
from generator.model.symbolic_arm import ArmModelOptions, SymbolicArm
from generator.model.symbolic_system import SystemModelOptions
from generator.reference import ArmReference

from helpers import GENERATED, needs_gcc

SYSTEM = "dual_puma560_rod"
PREFIX_H = "DUAL_PUMA560_ROD"


@pytest.fixture(autouse=True)
def _scratch_cwd(tmp_path, monkeypatch):
    """Run in a scratch folder: a generation without an output folder writes generated/<name>
    relative to the working directory, which must never be the repository's."""
    monkeypatch.chdir(tmp_path)


def _generate(out: Path, *options: str) -> dict:
    assert main(["generate", SYSTEM, "-o", str(out), "-q", *options]) == 0
    return json.loads((out / "manifest.json").read_text(encoding="utf-8"))


def _states(system, rng, count=20):
    for _ in range(count):
        th = system.home + rng.uniform(-0.3, 0.3, system.n)
        yield system.split(th), system.split(rng.normal(scale=1.5, size=system.n))


@needs_gcc
def test_friction_smooth_reaches_the_compiled_bias(tmp_path):
    out = tmp_path / "smooth"
    m = _generate(out, "--friction", "smooth")
    assert m["model_options"] == {"rotors": True, "friction": "smooth", "smooth_width": 0.01}
    committed = json.loads((GENERATED / SYSTEM / "manifest.json").read_text(encoding="utf-8"))
    assert m["inputs"] == committed["inputs"]
    assert m["description_sha256"] != committed["description_sha256"]
    c_file = f"{SYSTEM}.c"
    assert (out / c_file).read_text() != (GENERATED / SYSTEM / c_file).read_text()
    header = (out / f"{SYSTEM}.h").read_text()
    assert f'#define {PREFIX_H}_DESCRIPTION_SHA256 "{m["description_sha256"]}"' in header
    lib = binding.load(out)
    system = load_system(SYSTEM)
    worst, friction = 0.0, 0.0
    for i, mount in enumerate(system.arms):
        g = tuple(system.base_gravity(i))
        smooth = SymbolicArm(mount.arm, ArmModelOptions(gravity=g, friction="smooth"))
        plain = SymbolicArm(mount.arm, ArmModelOptions(gravity=g))
        ref = ArmReference(mount.arm, g)
        for qs, qds in _states(system, np.random.default_rng(5)):
            q, qd = qs[i], qds[i]
            got = getattr(lib, f"arm{i}_bias")(q, qd)
            want = np.array(smooth.bias(q, qd)).ravel()
            worst = worse(worst, relative_error(got, want))
            worst = worse(worst, relative_error(got, ref.bias(q, qd, "smooth", 0.01)))
            friction = worse(friction, relative_error(got, np.array(plain.bias(q, qd)).ravel()))
    assert worst <= 1e-10
    assert friction > 1e-3  # the friction term is really there


@needs_gcc
def test_no_rotors_reaches_the_compiled_mass_matrix(tmp_path):
    out = tmp_path / "no_rotors"
    m = _generate(out, "--no-rotors")
    assert m["model_options"] == {"rotors": False, "friction": "none", "smooth_width": 0.01}
    lib = binding.load(out)
    system = load_system(SYSTEM)
    worst, rotors = 0.0, 0.0
    for i, mount in enumerate(system.arms):
        g = system.base_gravity(i)
        bare = ArmReference(mount.arm, g, rotors=False)
        full = ArmReference(mount.arm, g)
        for qs, _ in _states(system, np.random.default_rng(6)):
            got = getattr(lib, f"arm{i}_mass_matrix")(qs[i])
            worst = worse(worst, relative_error(got, bare.mass_matrix(qs[i])))
            rotors = worse(rotors, relative_error(got, full.mass_matrix(qs[i])))
    assert worst <= 1e-10
    assert rotors > 1e-2  # the PUMA's rotor inertia is a large part of D


def test_cli_generate_options_are_validated(capsys):
    with pytest.raises(SystemExit):
        main(["generate", SYSTEM, "--friction", "coulomb"])
    assert "invalid choice" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["generate", "--help"])
    text = capsys.readouterr().out
    for opt in ("--friction", "--rotors", "--no-rotors"):
        assert opt in text


def _copy_system(folder: Path) -> Path:
    """dual_puma560_rod with both arms read from arms/my_puma.toml (a copy of the preset)."""
    (folder / "arms").mkdir(parents=True)
    arm = (resources.files("generator.presets.arms") / "puma560.toml").read_text(encoding="utf-8")
    (folder / "arms" / "my_puma.toml").write_text(arm, encoding="utf-8")
    text = (resources.files("generator.presets.systems") / f"{SYSTEM}.toml").read_text(
        encoding="utf-8"
    )
    assert text.count('arm = "puma560"') == 2
    text = text.replace('arm = "puma560"', 'arm = "arms/my_puma.toml"')
    path = folder / "rod.toml"
    path.write_text(text, encoding="utf-8")
    return path


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_manifest_hashes_every_arm_file(tmp_path):
    system = _copy_system(tmp_path / "a")
    arm_file = tmp_path / "a" / "arms" / "my_puma.toml"
    first = codegen.generate(str(system), tmp_path / "out1")
    m1 = json.loads(first.files["manifest.json"])
    assert m1["inputs"] == [
        {"kind": "system", "path": "rod.toml", "sha256": _sha(system)},
        {"kind": "arm", "path": "arms/my_puma.toml", "sha256": _sha(arm_file)},
    ]
    assert m1["description_sha256"] == codegen.description_digest(m1["inputs"], m1["model_options"])
    # the same files in another folder: the same manifest, header and C (no machine paths)
    elsewhere = codegen.generate(str(_copy_system(tmp_path / "b" / "deeper")), tmp_path / "b1")
    assert elsewhere.files == first.files
    # a heavier upper arm: a new arm hash and description hash, and other C
    text = arm_file.read_text(encoding="utf-8")
    assert text.count("mass = 17.4") == 1
    arm_file.write_text(text.replace("mass = 17.4", "mass = 18.4"), encoding="utf-8")
    second = codegen.generate(str(system), tmp_path / "out2")
    m2 = json.loads(second.files["manifest.json"])
    assert m2["inputs"][0] == m1["inputs"][0]
    assert m2["inputs"][1]["sha256"] == _sha(arm_file) != m1["inputs"][1]["sha256"]
    assert m2["description_sha256"] != m1["description_sha256"]
    assert second.files[f"{SYSTEM}.c"] != first.files[f"{SYSTEM}.c"]
    header = (tmp_path / "out2" / f"{SYSTEM}.h").read_text()
    assert f'#define {PREFIX_H}_DESCRIPTION_SHA256 "{m2["description_sha256"]}"' in header
    # the options enter the description hash too
    smooth = codegen.generate(
        str(system), tmp_path / "out3", options=SystemModelOptions(friction="smooth")
    )
    m3 = json.loads(smooth.files["manifest.json"])
    assert m3["inputs"] == m2["inputs"]
    assert m3["description_sha256"] != m2["description_sha256"]


def test_manifest_hashes_the_urdf(tmp_path):
    """A URDF arm: the URDF is an input; example-robot-data's by its spec, a local one relative
    to the system file."""
    preset = codegen.generate("dual_panda_rod", tmp_path / "preset")
    inputs = json.loads(preset.files["manifest.json"])["inputs"]
    assert [(i["kind"], i["path"]) for i in inputs] == [
        ("system", "preset:dual_panda_rod"),
        ("arm", "preset:panda"),
        ("urdf", "example-robot-data:panda_description/urdf/panda.urdf"),
    ]
    urdf_src = example_robot_data_root() / "panda_description" / "urdf" / "panda.urdf"
    assert inputs[2]["sha256"] == _sha(urdf_src)
    arms = tmp_path / "arms"
    arms.mkdir()
    urdf = arms / "panda.urdf"
    shutil.copy(urdf_src, urdf)
    arm = (resources.files("generator.presets.arms") / "panda.toml").read_text(encoding="utf-8")
    arm = re.sub(r'(?m)^urdf = ".*"$', 'urdf = "panda.urdf"', arm)
    (arms / "panda.toml").write_text(arm, encoding="utf-8")
    text = (resources.files("generator.presets.systems") / "dual_panda_rod.toml").read_text(
        encoding="utf-8"
    )
    system = tmp_path / "pandas.toml"
    system.write_text(text.replace('arm = "panda"', 'arm = "arms/panda.toml"'), encoding="utf-8")
    m1 = json.loads(codegen.generate(str(system), tmp_path / "o1").files["manifest.json"])
    assert [(i["kind"], i["path"]) for i in m1["inputs"]] == [
        ("system", "pandas.toml"),
        ("arm", "arms/panda.toml"),
        ("urdf", "arms/panda.urdf"),
    ]
    assert m1["inputs"][2]["sha256"] == inputs[2]["sha256"]
    body = urdf.read_text(encoding="utf-8")
    assert body.count('<mass value="4.970684"/>') == 1
    urdf.write_text(body.replace('<mass value="4.970684"/>', '<mass value="5.0"/>'))
    m2 = json.loads(codegen.generate(str(system), tmp_path / "o2").files["manifest.json"])
    assert m2["inputs"][:2] == m1["inputs"][:2]
    assert m2["inputs"][2]["sha256"] != m1["inputs"][2]["sha256"]
    assert m2["description_sha256"] != m1["description_sha256"]
