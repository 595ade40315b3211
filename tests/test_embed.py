"""Embedding as users do it (issue 13): ``multiarm generate --runtime`` folders and runtime_c/ in
CMake projects of their own, and the joint limits of the descriptions as the runtime's
defaults.

* A ``--runtime`` folder holds the model, a byte-identical copy of runtime_c's sources, an
  example and one CMakeLists.txt; an out-of-tree app that adds it with ``add_subdirectory`` and
  links ``<prefix>::runtime`` builds with plain ``cmake`` (gcc, and clang when present), and
  its one step at home equals the Python binding's step (``runtime_binding.Controller``) on the
  same inputs.
* Two ``--runtime`` folders of different prefixes, the committed generated folder and runtime_c
  in one parent project configure and build (the layout that used to fail with "add_library
  cannot create target ... already exists"); a second model with a taken prefix is refused.
* runtime_c as a subproject builds no tests, runs no Python, leaves CMAKE_BUILD_TYPE alone.
* A UR5 from example-robot-data: its URDF's <limit effort velocity>, read here with xml.etree,
  are the header's <PREFIX>_TAU_MAX / <PREFIX>_QD_MAX and the runtime's default tau_max /
  qd_max.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from generator import cli, load_arm
from generator.codegen import emit
from generator.codegen.embed import runtime_source_dir
from generator.description.kinematics import hand_pose
from generator.description.system import load_system
from generator.description.urdf import example_robot_data_root
from generator.resources import runtime_files

from helpers import (
    ROOT,
    assert_example_step_is_the_bindings,
    example_torques,
    needs,
    needs_cmake,
    run,
)

RUNTIME_C = ROOT / "runtime_c"
COMMITTED = ROOT / "generated" / "dual_puma560_rod"
COMPILERS = ["gcc", pytest.param("clang", marks=needs("clang"))]


def _generate(tmp: Path, system: str, prefix: str, *extra: str) -> Path:
    out = tmp / prefix
    argv = ["generate", system, "-o", str(out), "--prefix", prefix, "-q", *extra]
    assert cli.main(argv) == 0
    return out


@pytest.fixture(scope="module")
def folders(tmp_path_factory) -> dict[str, Path]:
    """``--runtime`` folders: the dual PUMA as ``alpha``, the dual Panda as ``beta``."""
    tmp = tmp_path_factory.mktemp("runtime_folders")
    return {
        "alpha": _generate(tmp, "dual_puma560_rod", "alpha", "--runtime"),
        "beta": _generate(tmp, "dual_panda_rod", "beta", "--runtime"),
    }


def _cmake(source: Path, build: Path, *args: str, cc: str = "gcc") -> str:
    out = run(["cmake", "-S", str(source), "-B", str(build), f"-DCMAKE_C_COMPILER={cc}", *args])
    return out + run(["cmake", "--build", str(build), "-j", "2"])


# ---- the folder -------------------------------------------------------------------------------


def test_runtime_folder_contents(folders, tmp_path):
    d = folders["alpha"]
    files = sorted(p.relative_to(d).as_posix() for p in d.rglob("*") if p.is_file())
    runtime = runtime_files(RUNTIME_C)
    assert runtime[0] == "include/multiarm_runtime.h" and "src/runtime_internal.h" in runtime
    assert {"src/runtime_law.c", "src/runtime_board.c"} <= set(runtime)
    # the whole runtime: every header and source of runtime_c/include and runtime_c/src
    assert set(runtime) == {
        p.relative_to(RUNTIME_C).as_posix()
        for sub in ("include", "src")
        for p in (RUNTIME_C / sub).iterdir()
        if p.suffix in (".c", ".h")
    }
    assert files == sorted(
        [
            "CMakeLists.txt",
            "README.md",
            "alpha.c",
            "alpha.h",
            "example/main.c",
            "manifest.json",
        ]
        + [f"runtime/{rel}" for rel in runtime]
    )
    for rel in runtime:
        assert (d / "runtime" / rel).read_bytes() == (RUNTIME_C / rel).read_bytes(), rel
    assert runtime_source_dir().resolve() == RUNTIME_C.resolve()
    m = json.loads((d / "manifest.json").read_text())
    assert m["files"]["runtime"] == [f"runtime/{rel}" for rel in runtime]
    assert m["files"]["example"] == "example/main.c" and m["files"]["sources"] == ["alpha.c"]
    cmake = (d / "CMakeLists.txt").read_text()
    for line in (
        "add_library(alpha::model ALIAS alpha_model)",
        "add_library(alpha::runtime ALIAS alpha_runtime)",
        "add_executable(alpha_example example/main.c)",
    ):
        assert line in cmake
    assert "alpha::runtime" in (d / "README.md").read_text()
    # only the example prints: no stdio in the libraries
    for lib in ["alpha.c"] + [f"runtime/{rel}" for rel in runtime]:
        assert "<stdio.h>" not in (d / lib).read_text(), lib
    assert "#include <stdio.h>" in (d / "example" / "main.c").read_text()
    # without --runtime the folder is as before: the model files only
    plain = _generate(tmp_path, "dual_puma560_rod", "alpha")
    assert sorted(p.name for p in plain.iterdir()) == [
        "CMakeLists.txt",
        "README.md",
        "alpha.c",
        "alpha.h",
        "manifest.json",
    ]
    for name in ("alpha.c", "alpha.h"):
        assert (plain / name).read_bytes() == (d / name).read_bytes()


@pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")
def test_compile_script_builds_the_runtime_folder(folders):
    """.ci/compile_generated.sh on a --runtime folder: the runtime's object too, in every
    configuration (gcc, clang, Cortex-M7/M4F when installed), with its nm checks."""
    env = None
    if not all(shutil.which(c) for c in ("clang", "arm-none-eabi-gcc")):
        env = {**os.environ, "MULTIARM_ALLOW_MISSING_COMPILERS": "1"}
    proc = subprocess.run(
        ["bash", str(ROOT / ".ci" / "compile_generated.sh"), str(folders["alpha"])],
        capture_output=True,
        text=True,
        env=env,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    objects = [Path(rel).stem + ".o" for rel in runtime_files(RUNTIME_C) if rel.endswith(".c")]
    for obj in objects:
        assert f"undefined in {obj}" in proc.stdout, obj
    if shutil.which("arm-none-eabi-gcc"):
        cross = proc.stdout.split("arm-none-eabi-size (cortex-m4f-float", 1)
        assert len(cross) == 2 and all(obj in cross[1] for obj in objects)


# ---- an out-of-tree app -----------------------------------------------------------------------

APP = """cmake_minimum_required(VERSION 3.21)
project(app C)
add_subdirectory({folder} alpha)
add_executable(app {folder}/example/main.c)
target_link_libraries(app PRIVATE alpha::runtime)
"""


@needs_cmake
@pytest.mark.parametrize("cc", COMPILERS)
def test_out_of_tree_app_step_equals_the_binding(folders, tmp_path, cc):

    d = folders["alpha"]
    (tmp_path / "CMakeLists.txt").write_text(APP.format(folder=d.as_posix()))
    # plain cmake (no build type), with the strict warnings a careful user sets
    _cmake(tmp_path, tmp_path / "build", "-DCMAKE_C_FLAGS=-Wall -Wextra -Wpedantic -Werror", cc=cc)
    stdout = run([str(tmp_path / "build" / "app")])
    home = load_system("dual_puma560_rod").home
    assert_example_step_is_the_bindings(stdout, d, home)


# ---- many folders and runtime_c in one project -------------------------------------------------

PARENT = """cmake_minimum_required(VERSION 3.21)
project(parent C)
add_subdirectory({alpha} alpha)
add_subdirectory({beta} beta)
add_subdirectory({committed} committed)       # the model runtime_c uses, added first
add_subdirectory({runtime_c} runtime_c)
add_subdirectory({committed} committed_again) # harmless
add_executable(app_alpha {alpha}/example/main.c)
target_link_libraries(app_alpha PRIVATE alpha::runtime)
add_executable(app_beta {beta}/example/main.c)
target_link_libraries(app_beta PRIVATE beta::runtime)
add_executable(app_rod rod.c)
target_link_libraries(app_rod PRIVATE dual_puma560_rod::runtime)
add_executable(two_models two_models.c)
target_link_libraries(two_models PRIVATE alpha::model beta::model)
"""

ROD_MAIN = r"""
#include "multiarm_runtime.h"
static dual_puma560_rod_controller c;
static dual_puma560_rod_ctrl_scratch s;
int main(void) {
  dual_puma560_rod_ctrl_params p;
  dual_puma560_rod_ctrl_defaults(&p);
  return dual_puma560_rod_ctrl_init(&c, &s) != MA_CTRL_OK || dual_puma560_rod_ctrl_validate(&p);
}
"""

TWO_MODELS = r"""
#include "alpha.h"
#include "beta.h"
static alpha_work wa;
static beta_work wb;
int main(void) {
  static const alpha_real qa[ALPHA_N] = ALPHA_HOME;
  static const beta_real qb[BETA_N] = BETA_HOME;
  alpha_real za[ALPHA_NU], Ra[9], pa[3];
  beta_real zb[BETA_NU], Rb[9], pb[3];
  return alpha_z(qa, za, Ra, pa, &wa) != 0 || beta_z(qb, zb, Rb, pb, &wb) != 0 ||
         !(za[0] == za[0]);
}
"""


@needs_cmake
def test_two_folders_and_runtime_c_in_one_project(folders, tmp_path):
    paths = {
        "alpha": folders["alpha"].as_posix(),
        "beta": folders["beta"].as_posix(),
        "committed": COMMITTED.as_posix(),
        "runtime_c": RUNTIME_C.as_posix(),
    }
    (tmp_path / "CMakeLists.txt").write_text(PARENT.format(**paths))
    (tmp_path / "rod.c").write_text(ROD_MAIN)
    (tmp_path / "two_models.c").write_text(TWO_MODELS)
    build = tmp_path / "build"
    _cmake(tmp_path, build)
    for app in ("app_alpha", "app_beta", "app_rod", "two_models"):
        proc = subprocess.run([str(build / app)], capture_output=True, text=True)
        assert proc.returncode == 0, (app, proc.stdout, proc.stderr)
    assert example_torques(run([str(build / "app_beta")]))[2].shape == (14,)


@needs_cmake
def test_a_taken_prefix_is_refused(folders, tmp_path):
    copy = tmp_path / "alpha_copy"
    shutil.copytree(folders["alpha"], copy)
    (tmp_path / "CMakeLists.txt").write_text(
        "cmake_minimum_required(VERSION 3.21)\nproject(parent C)\n"
        f"add_subdirectory({folders['alpha'].as_posix()} alpha)\nadd_subdirectory(alpha_copy)\n"
    )
    proc = subprocess.run(
        ["cmake", "-S", str(tmp_path), "-B", str(tmp_path / "build")],
        capture_output=True,
        text=True,
    )
    assert proc.returncode != 0
    err = " ".join(proc.stderr.split())  # CMake wraps its messages where the path ends
    assert "defines a model with this prefix already" in err
    assert "already exists" not in err  # CMake's own target clash is never reached


SUBPROJECT = """cmake_minimum_required(VERSION 3.21)
project(parent C)
add_subdirectory({runtime_c} runtime_c)
add_executable(app rod.c)
target_link_libraries(app PRIVATE dual_puma560_rod::runtime)
"""


@needs_cmake
def test_runtime_c_as_a_subproject(tmp_path):
    """No tests, examples or Python, no build type set on the parent; the two libraries only."""
    (tmp_path / "CMakeLists.txt").write_text(SUBPROJECT.format(runtime_c=RUNTIME_C.as_posix()))
    (tmp_path / "rod.c").write_text(ROD_MAIN)
    build = tmp_path / "build"
    log = run(["cmake", "-S", str(tmp_path), "-B", str(build)])
    assert "top level=OFF" in log and "test_law skipped" not in log
    cache = (build / "CMakeCache.txt").read_text()
    assert re.search(r"^CMAKE_BUILD_TYPE:STRING=$", cache, re.M), "the build type was set"
    for var in ("MULTIARM_PYTHON", "MULTIARM_BUILD_TESTS", "MULTIARM_SANITIZE"):
        assert var not in cache
    targets = run(["cmake", "--build", str(build), "--target", "help"])
    assert "dual_puma560_rod_runtime" in targets and "dual_puma560_rod_model" in targets
    for t in ("test_law", "test_params", "test_sensor", "fuzz_step", "rt_loop", "embedded_step"):
        assert t not in targets, t
    run(["cmake", "--build", str(build), "-j", "2"])
    assert subprocess.run([str(build / "app")]).returncode == 0
    ctest = subprocess.run(["ctest", "-N"], cwd=build, capture_output=True, text=True).stdout
    assert "Total Tests: 0" in ctest


# ---- joint limits of a URDF arm ---------------------------------------------------------------

UR5_URDF = "ur_description/urdf/ur5_robot.urdf"
UR5_ARM = f"""name = "ur5"
convention = "urdf"
urdf = "example-robot-data:{UR5_URDF}"
base_link = "base_link"
tip_link = "tool0"
"""


def _ur5_pair(tmp_path: Path):
    """Two UR5 facing each other 1.2 m apart, tool down at the usual home, holding the dual PUMA
    system's object halfway between the tools (grasps solved so that the chain closes)."""
    (tmp_path / "ur5.toml").write_text(UR5_ARM)
    arm = load_arm(tmp_path / "ur5.toml")
    home = np.radians([0.0, -90.0, 90.0, -90.0, -90.0, 0.0])
    base1 = np.eye(4)
    base1[:3, :3] = np.diag([-1.0, -1.0, 1.0])  # turned by 180 degrees about z
    base1[0, 3] = 1.2
    hands = [hand_pose(arm, home), base1 @ hand_pose(arm, home)]
    t_a = hands[0].copy()
    t_a[:3, 3] = 0.5 * (hands[0][:3, 3] + hands[1][:3, 3])
    template = load_system("dual_puma560_rod")
    mounts = tuple(
        dataclasses.replace(m, arm=arm, base=b, grasp=np.linalg.solve(h, t_a), home=home.copy())
        for m, b, h in zip(template.arms, (np.eye(4), base1), hands, strict=True)
    )
    return dataclasses.replace(template, name="dual_ur5", arms=mounts, path="<memory>")


def _urdf_limits(attribute: str) -> list[float]:
    """<limit attribute> of the UR5's six joints, read from the URDF file with xml.etree."""
    root = ET.parse(example_robot_data_root() / UR5_URDF).getroot()
    joints = {j.get("name"): j for j in root.findall("joint")}
    names = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
    return [float(joints[f"{n}_joint"].find("limit").get(attribute)) for n in names]


@pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")
def test_ur5_urdf_limits_are_the_header_macros_and_the_runtime_defaults(tmp_path):
    from generator.codegen.runtime_binding import Controller

    effort, velocity = _urdf_limits("effort"), _urdf_limits("velocity")
    assert effort[3:] == [28.0] * 3 and velocity[3:] == [3.2] * 3  # the wrist of the issue
    d = tmp_path / "ur5"
    emit.generate_system(_ur5_pair(tmp_path), d, prefix="ur5_pair")
    header = (d / "ur5_pair.h").read_text()
    for macro, want in (("TAU_MAX", effort), ("QD_MAX", velocity)):
        m = re.search(rf"#define UR5_PAIR_{macro} \{{(.*)\}}", header)
        assert m, macro
        assert [float(v) for v in re.findall(r"_C\(([^)]*)\)", m.group(1))] == want * 2
    ctrl = Controller(d)
    np.testing.assert_array_equal(ctrl.tau_max, effort * 2)
    np.testing.assert_array_equal(ctrl.qd_max, velocity * 2)
    assert ctrl.validate() == 0
    # the speed limit is the fault threshold: just above it at home faults, just below does not
    home = np.tile(np.radians([0.0, -90.0, 90.0, -90.0, -90.0, 0.0]), 2)
    z = ctrl.model.z(home)[0]
    zero = np.zeros(ctrl.nu)
    for scale, fault in ((0.99, 0), (1.01, 1)):
        ctrl.reset()
        dtheta = np.zeros(ctrl.n)
        dtheta[5] = scale * velocity[5]
        assert ctrl.step(home, dtheta, zero, z, zero, zero, zero)["fault"] == fault


@needs_cmake
def test_generated_cmake_defaults_to_release_only_on_its_own(tmp_path):
    """Plain ``cmake`` on a generated folder builds Release (issue 28: it built the model
    unoptimised); added to a parent project, the folder leaves the parent's build type alone."""
    from helpers import GENERATED

    folder = GENERATED / "dual_puma560_rod"

    def cache(build):
        text = (build / "CMakeCache.txt").read_text(encoding="utf-8")
        return re.search(r"^CMAKE_BUILD_TYPE:STRING=(.*)$", text, re.M).group(1)

    alone = tmp_path / "alone"
    subprocess.run(["cmake", "-S", str(folder), "-B", str(alone)], check=True, capture_output=True)
    assert cache(alone) == "Release"
    chosen = tmp_path / "chosen"
    cmd = ["cmake", "-S", str(folder), "-B", str(chosen), "-DCMAKE_BUILD_TYPE=Debug"]
    subprocess.run(cmd, check=True, capture_output=True)
    assert cache(chosen) == "Debug"
    parent = tmp_path / "parent"
    parent.mkdir()
    (parent / "CMakeLists.txt").write_text(
        "cmake_minimum_required(VERSION 3.13)\nproject(app LANGUAGES C)\n"
        f'add_subdirectory("{folder.as_posix()}" model)\n',
        encoding="utf-8",
    )
    sub = tmp_path / "sub"
    subprocess.run(["cmake", "-S", str(parent), "-B", str(sub)], check=True, capture_output=True)
    assert cache(sub) == ""
