"""``multiarm view`` (issue 28): the picture is made, marked as ours, never written over a user's
file, and what it draws is where Pinocchio puts it.

The scene's hand positions are compared with Pinocchio's forward kinematics of the closed chain
(``reference.closed_chain``, its own algorithms) to 1e-9 m (double round-off over a few
hundred operations on metre-sized numbers). The picture is checked in pixels: O_a from
Pinocchio, projected through the figure's own transforms, lands on the magenta dot drawn there
(the dot is 90 pt², about 10 px across, so the pixel at the projection must be magenta while a
pixel 40 px away is not).
"""

from __future__ import annotations

import numpy as np
import pytest

from generator.cli import main
from generator.description.system import load_system
from generator.reference.closed_chain import ClosedChain
from generator.view import OBJECT_COLOUR, draw, pixel, scene

SYSTEMS = ["dual_puma560_rod", "triple_puma560_plate"]


@pytest.mark.parametrize("name", SYSTEMS)
def test_the_scene_is_pinocchios_geometry(name):
    system = load_system(name)
    chain = ClosedChain(system)
    home = np.concatenate([m.home for m in system.arms])
    s = scene(system)
    for i in range(system.r):
        assert np.abs(s.hands[i] - chain.hand_pose(home, i)).max() < 1e-9
        assert np.abs(s.chains[i][-1] - chain.hand_pose(home, i)[:3, 3]).max() < 1e-9
    assert np.abs(s.object_pose - chain.object_pose(home)).max() < 1e-9


@pytest.mark.parametrize("name", SYSTEMS)
def test_the_object_frame_is_where_pinocchio_puts_it_in_the_picture(name, tmp_path):
    import matplotlib.image as mpimg

    system = load_system(name)
    o_a = ClosedChain(system).object_pose(np.concatenate([m.home for m in system.arms]))[:3, 3]
    fig, ax, _ = draw(system)
    col, row = pixel(fig, ax, o_a)
    path = tmp_path / "v.png"
    fig.savefig(path)
    img = mpimg.imread(path)[..., :3]
    want = np.array([int(OBJECT_COLOUR[k : k + 2], 16) / 255 for k in (1, 3, 5)])
    r, c = int(round(row)), int(round(col))
    assert np.abs(img[r, c] - want).max() < 0.1, (r, c, img[r, c])
    assert np.abs(img[r, min(c + 40, img.shape[1] - 1)] - want).max() > 0.3


def test_view_writes_a_png_and_keeps_a_users_file(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["view", "dual_puma560_rod"]) == 0
    png = tmp_path / "dual_puma560_rod.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["view", "dual_puma560_rod", "--azim", "30"]) == 0  # ours: replaced
    mine = tmp_path / "mine.png"
    mine.write_bytes(b"a user's picture")
    capsys.readouterr()
    assert main(["view", "dual_puma560_rod", "-o", str(mine)]) == 2
    assert "was not written by multiarm view" in capsys.readouterr().err
    assert mine.read_bytes() == b"a user's picture"
    assert main(["view", "dual_puma560_rod", "-o", str(mine), "--force"]) == 0
    assert mine.read_bytes()[:4] == b"\x89PNG"


def test_a_frame_of_a_run_is_pinocchios_geometry_at_its_angles():
    """``scene`` at joint angles other than home (what every GIF frame draws) is Pinocchio's
    forward kinematics there."""
    from generator.reference.closed_chain import random_state

    system = load_system("dual_puma560_rod")
    chain = ClosedChain(system)
    state = random_state(system, np.random.default_rng(4))
    s = scene(system, state.q)
    for i in range(system.r):
        assert np.abs(s.hands[i] - chain.hand_pose(state.q, i)).max() < 1e-9
    assert np.abs(s.object_pose - state.T_a).max() < 1e-9


def test_simulate_writes_the_run_as_a_gif(tmp_path, capsys):
    from PIL import Image

    gif = tmp_path / "run.gif"
    args = ["simulate", "press", "--duration", "0.2", "-q", "--out", str(tmp_path / "r")]
    assert main([*args, "--video", str(gif)]) in (0, 1)
    with Image.open(gif) as im:
        # 15 per simulated second: 0, 1/15 and 2/15 s (the 0.2 s run ends before 3/15)
        assert im.format == "GIF" and im.n_frames == 3
    capsys.readouterr()
    assert main([*args, "--video", str(gif)]) == 2  # there already: refused before the run
    assert "exists; pass --force" in capsys.readouterr().err
