"""Writes and executes the notebooks of this folder from the cell lists below (the .ipynb files
are outputs: edit here and run `make notebooks`). tests/test_notebooks.py executes them again."""

from pathlib import Path

import nbformat
from nbclient import NotebookClient
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

from generator.files import replace_atomically

HERE = Path(__file__).parent

DERIVATION = [
    new_markdown_cell(
        "# 01 Derivation: the grasp matrices, the sticks, the PUMA 560 Jacobian, block structure\n"
        "SymPy forms of the constant matrices of the paper's §2 "
        "([docs/model.md](../docs/model.md#grasp-matrices)), "
        "the stick matrix D_bi, the PUMA 560 hand Jacobian in closed form, and the sparsity of J "
        "and H that makes the model's cost linear in r."
    ),
    new_code_cell(
        "%matplotlib inline\nimport numpy as np\nimport sympy as sp\n"
        "import matplotlib.pyplot as plt\nfrom IPython.display import Math, display\n"
        "from generator.model import grasp_matrices as gm\n"
        "I6 = sp.Symbol('I_6', commutative=True)\n\n"
        "def blocks(m, r_rows, r_cols):\n"
        '    """A 6x6-block matrix of multiples of I6, shown at block level."""\n'
        "    return sp.Matrix(r_rows, r_cols, lambda i, j: m[6 * i, 6 * j] * I6)"
    ),
    new_markdown_cell("## W, W⁺, V, U, U⁻¹ for r = 2 and r = 3 (block level, I₆ the 6×6 identity)"),
    new_code_cell(
        "for r in (2, 3):\n"
        "    display(Math(rf'r = {r}:\\quad W = ' + sp.latex(blocks(gm.W(r), 1, r))\n"
        "                 + r',\\quad W^+ = ' + sp.latex(blocks(gm.W_pinv(r), r, 1))))\n"
        "    display(Math(r'V = ' + sp.latex(blocks(gm.V(r), r, r - 1))\n"
        "                 + r',\\quad U = ' + sp.latex(blocks(gm.U(r), r, r))\n"
        "                 + r',\\quad U^{-1} = ' + sp.latex(blocks(gm.U_inv(r), r, r))))\n"
        "    assert gm.U_inv(r) * gm.U(r) == sp.eye(6 * r)  # exact\n"
        "    assert gm.W(r) * gm.V(r) == sp.zeros(6, 6 * (r - 1))\n"
        "print('U^-1 U = I and W V = 0 hold exactly for r = 2, 3')"
    ),
    new_markdown_cell("## The stick matrix D_bi = D(l_hi): f_bi = D_bi f_hi"),
    new_code_cell(
        "lx, ly, lz = sp.symbols('l_x l_y l_z', real=True)\n"
        "l = sp.Matrix([lx, ly, lz])\n"
        "skew = sp.Matrix([[0, -lz, ly], [lz, 0, -lx], [-ly, lx, 0]])\n"
        "D = sp.Matrix(sp.BlockMatrix([[sp.eye(3), sp.zeros(3)], [-skew, sp.eye(3)]]))\n"
        "display(Math(r'D(l) = ' + sp.latex(D)))\n"
        "display(Math(r'D(l)^{-T} = ' + sp.latex(sp.simplify(D.inv().T))))"
    ),
    new_markdown_cell(
        "## The PUMA 560 hand Jacobian in closed form\n"
        "From `generator.model.sympy_arm` (exact rationals of the DH table, energy-route "
        "derivation); "
        "the first column and the angular rows, simplified."
    ),
    new_code_cell(
        "import generator\nfrom generator.model.sympy_arm import sympy_arm\n"
        "puma = sympy_arm(generator.load_arm('puma560'))\n"
        "J = puma.J\n"
        "col0 = sp.simplify(J[:, 0])\n"
        "display(Math(r'J_{:,1} = ' + sp.latex(col0)))\n"
        "display(Math(r'J_{\\omega} = ' + sp.latex(sp.simplify(J[3:, :3]))))"
    ),
    new_markdown_cell(
        "## Block structure of J and H\n"
        "J = Uᵀ D_h⁻ᵀ J_h is dense by blocks (every arm enters the mean s_a), but H = D J⁺ + Jᵀ "
        "M'_a "
        "has the structure of U⁻ᵀ: arm i's rows are non-zero only in the object columns, its own "
        "internal columns and (for the last arm) all internal columns."
    ),
    new_code_cell(
        "from generator.description.system import load_system\n"
        "from generator.model.symbolic_system import symbolic_system\n"
        "fig, axes = plt.subplots(1, 4, figsize=(14, 4))\n"
        "for k, name in enumerate(('dual_puma560_rod', 'triple_puma560_plate')):\n"
        "    system = load_system(name)\n"
        "    model = symbolic_system(system)\n"
        "    th = system.home + 0.1\n"
        "    for j, (label, m) in enumerate((('J', model.J(th)), ('H', model.H(th)))):\n"
        "        ax = axes[2 * k + j]\n"
        "        ax.spy(np.abs(np.array(m)) > 1e-12, markersize=2)\n"
        "        ax.set_title(f'{label}, r = {system.r}')\n"
        "        for x in range(6, 6 * system.r, 6):\n"
        "            ax.axvline(x - 0.5, color='0.7', lw=0.5)\n"
        "fig.tight_layout()\nplt.show()"
    ),
]

SYMBOLIC_VS_NUMERIC = [
    new_markdown_cell(
        "# 02 Symbolic versus numeric\n"
        "The CasADi model, the compiled generated C and Pinocchio at many random consistent "
        "states of the dual-PUMA system: the distribution of the relative error per quantity, "
        "then the model's cost against the number of arms r. (Errors that are exactly zero are "
        "drawn "
        "at 1e-18.)"
    ),
    new_code_cell(
        "%matplotlib inline\nimport numpy as np\nimport matplotlib.pyplot as plt\n"
        "from generator.description.system import load_system\n"
        "from generator.model.symbolic_system import symbolic_system\n"
        "from generator.codegen.binding import load\nfrom generator.codegen import generate\n"
        "from generator.reference.check import _PinocchioArms\n"
        "from generator.reference.closed_chain import random_state\n"
        "from generator.model.symbolic_system import SystemModelOptions\n"
        "from generator.model.accuracy import relative_error\n"
        "import tempfile\n"
        "system = load_system('dual_puma560_rod')\nsymbolic = symbolic_system(system)\n"
        "out = tempfile.mkdtemp() + '/model'\ngenerate('dual_puma560_rod', out)\n"
        "compiled = load(out)\n"
        "pin_arms = _PinocchioArms(system, SystemModelOptions())"
    ),
    new_code_cell(
        "names = ('p_h', 'J_h', 'Jdot_qdot_h', 'D', 'E')\n"
        "errors = {'CasADi': {k: [] for k in names}, 'generated C': {k: [] for k in names}}\n"
        "rng = np.random.default_rng(0)\n"
        "for _ in range(300):\n"
        "    s = random_state(system, rng)\n"
        "    ref = pin_arms.terms(s.q, s.qd)\n"
        "    for label, model in (('CasADi', symbolic), ('generated C', compiled)):\n"
        "        for k, v in zip(names, model.arm_terms(s.q, s.qd)):\n"
        "            v = np.asarray(v).reshape(ref[k].shape)\n"
        "            errors[label][k].append(max(relative_error(v, ref[k]), 1e-18))\n"
        "fig, axes = plt.subplots(1, 2, figsize=(11, 3.5), sharey=True)\n"
        "for ax, (label, per) in zip(axes, errors.items()):\n"
        "    for k in names:\n"
        "        ax.hist(np.log10(per[k]), bins=30, histtype='step', label=k)\n"
        "    ax.set_title(f'{label} vs Pinocchio, 300 states')\n"
        "    ax.set_xlabel('log10 relative error')\n"
        "axes[0].legend()\nplt.show()\n"
        "print({label: {k: f'{max(v):.1e}' for k, v in per.items()} for label, per in "
        "errors.items()})\n"
        "from generator.reference.check import TOLERANCE\n"
        "worst = max(max(v) for per in errors.values() for v in per.values())\n"
        "assert worst <= TOLERANCE['per-arm'], worst  # both agree with Pinocchio"
    ),
    new_markdown_cell("## Cost against r (ring of PUMA 560 arms)"),
    new_code_cell(
        "from generator.bench.scaling import model_cost\n"
        "rs = [1, 2, 3, 4, 8, 16]\ncosts = [model_cost(r) for r in rs]\n"
        "fig, ax = plt.subplots(figsize=(6, 3.5))\n"
        "for k in ('u', 'Jdot_qdot', 'H', 'L', 'sensor'):\n"
        "    ax.plot(rs, [c[k] for c in costs], 'o-', label=k)\n"
        "ax.set_xlabel('arms r')\nax.set_ylabel('scalar operations')\nax.legend()\n"
        "ax.grid(alpha=0.3)\n"
        "plt.show()\n"
        "print('H(16) / H(2) =', round(costs[-1]['H'] / costs[1]['H'], 2), '(8x the arms)')\n"
        "# linear in r: 8x the arms costs about 8x (a quadratic cost would be 64x)\n"
        "assert 4 < costs[-1]['H'] / costs[1]['H'] < 16"
    ),
]

EXPERIMENTS = [
    new_markdown_cell(
        "# 03 The paper's experiments, short runs\n"
        "The C runtime (law (7), sampled every 7 ms with zero-order hold) controls Pinocchio's "
        "closed chain of two PUMA 560 and the rod (RK4 at 1 ms, friction and rotor inertia on). "
        "Shortened runs of `press` and `surface`, the first seconds of `track`, and the control "
        "experiment (force terms off). Full runs: `multiarm simulate "
        "{track,press,surface,control}`."
    ),
    new_code_cell(
        "%matplotlib inline\nimport json, tempfile\nfrom pathlib import Path\nimport numpy as np\n"
        "from IPython.display import Image, display\n"
        "from generator.description.system import load_system\n"
        "from generator.simulation import simulate\n"
        "from generator.simulation.experiments import metrics as M\n"
        "from generator.simulation.experiments.scenarios import Scenario, experiment_by_name\n"
        "from generator.simulation.experiments.plots import figure\n"
        "system = load_system('dual_puma560_rod')\nout = Path(tempfile.mkdtemp())\n"
        "def run(name, duration, **kw):\n"
        "    scenario = Scenario(system, experiment_by_name(name))\n"
        "    result, _ = simulate(system, scenario, duration=duration, **kw)\n"
        "    m = M.compute(result, scenario)\n"
        "    return scenario, result, m"
    ),
    new_code_cell(
        "scenario, result, m = run('press', 2.0)\n"
        "print({k: round(v, 4) for k, v in m.items() if 'contact' in k or 'internal' in k})\n"
        "assert m['faults'] == 0 and m['saturated_steps'] == 0\n"
        "display(Image(figure(result, scenario, out / 'press.png', dpi=55)))"
    ),
    new_code_cell(
        "scenario, result, m = run('surface', 4.0)\n"
        "print({k: round(v, 4) for k, v in m.items() if 'contact' in k or 'internal' in k})\n"
        "assert m['faults'] == 0 and m['saturated_steps'] == 0\n"
        "display(Image(figure(result, scenario, out / 'surface.png', dpi=55)))"
    ),
    new_code_cell(
        "on = run('track', 3.0)\noff = run('track', 3.0, force_terms=False)\n"
        "for label, (_, _, m) in (('force terms on', on), ('force terms off', off)):\n"
        "    print(f\"{label:>16}: position RMS {m['position_rms_mm']:.2f} mm, \"\n"
        "          f\"internal force RMS {m['internal_force_rms_N']:.2f} N\")\n"
        "# the internal-force terms of the law cut the internal force\n"
        "assert off[2]['internal_force_rms_N'] > on[2]['internal_force_rms_N']\n"
        "assert on[2]['position_rms_mm'] < 1.0\n"
        "display(Image(figure(off[1], off[0], out / 'control.png', compare=on[1],\n"
        "                     labels=('force terms off', 'force on'), dpi=55)))"
    ),
]

NEW_SYSTEM = [
    new_markdown_cell(
        "# 04 Your own robots, end to end\n"
        "The path a user takes with arms the project does not ship: two UR5s (the URDF of "
        "example-robot-data) holding a box. A *partial* system file gives the arms, bases, "
        "grasps and the object, not the homes; `multiarm close` solves them, `view` draws the "
        "cell, `check` compares the model with Pinocchio, `generate` emits the C and `simulate` "
        "runs the paper's track on it. Every step is the command a user types (run from a "
        "scratch folder holding a copy of `examples/`)."
    ),
    new_code_cell(
        "import shutil, subprocess, sys, tempfile\nfrom pathlib import Path\n"
        "from IPython.display import Image, display\nimport generator\n"
        "work = Path(tempfile.mkdtemp())\n"
        "checkout = Path(generator.__file__).parents[1]  # examples/ is in the checkout\n"
        "shutil.copytree(checkout / 'examples', work / 'examples')\n"
        "systems = work / 'examples' / 'systems'\n"
        "(systems / 'ur5_pair_box.closed.toml').unlink()  # the user has only the partial file\n"
        "def multiarm(*args):\n"
        "    run = subprocess.run([sys.executable, '-m', 'generator', *args], cwd=systems,\n"
        "                         capture_output=True, text=True)\n"
        "    text = run.stdout.strip() or run.stderr.strip()\n"
        "    # wall-clock times differ run to run; the rest of the output does not\n"
        "    print('\\n'.join(x for x in text.splitlines() if ' wall' not in x))\n"
        "    assert run.returncode in (0, 1), run.stderr\n"
        "print(''.join((systems / 'ur5_pair_box.toml').read_text().splitlines(True)[17:40]))"
    ),
    new_markdown_cell(
        "**close**: the homes by inverse kinematics onto the grasps at `[object] pose`."
    ),
    new_code_cell(
        "multiarm('close', 'ur5_pair_box.toml')\n"
        "print('\\n'.join((systems / 'ur5_pair_box.closed.toml').read_text().splitlines()[:4]))"
    ),
    new_markdown_cell("**view**: the closed cell at home, to see that it is the cell you meant."),
    new_code_cell(
        "multiarm('view', 'ur5_pair_box.closed.toml', '-o', 'cell.png')\n"
        "display(Image(systems / 'cell.png', width=560))"
    ),
    new_markdown_cell(
        "**check**: the symbolic model against Pinocchio at random consistent states "
        "(per arm, statics, closed-chain dynamics, the control step)."
    ),
    new_code_cell("multiarm('check', 'ur5_pair_box.closed.toml', '--samples', '5')"),
    new_markdown_cell("**generate**: the C (model, runtime, example and CMake) for this system."),
    new_code_cell(
        "multiarm('generate', 'ur5_pair_box.closed.toml', '--runtime', '-o', 'c', '-q')\n"
        "print(sorted(p.name for p in (systems / 'c').iterdir()))"
    ),
    new_markdown_cell(
        "**simulate**: the track (compressed to 4 s) on the realistic Pinocchio plant with that "
        "C as the controller; the figure and the targets."
    ),
    new_code_cell(
        "multiarm('simulate', 'track', '--short', '--system', 'ur5_pair_box.closed.toml',\n"
        "         '--generated', 'c', '--out', 'run', '-q')\n"
        "display(Image(systems / 'run' / 'track.png', width=640))"
    ),
]


def build(name: str, cells: list):
    """The notebook of ``cells``, executed (nbclient), its outputs as the committed copy
    carries them: no execution timestamps (``record_timing=False``) and cell ids from the cell
    order, so that an unchanged run gives the same file."""
    nb = new_notebook(
        cells=cells,
        metadata={
            "kernelspec": {"name": "python3", "display_name": "Python 3", "language": "python"}
        },
    )
    for k, cell in enumerate(nb.cells):
        cell["id"] = f"{name}-{k}"  # nbformat draws random ids: every write would differ
    NotebookClient(
        nb,
        timeout=600,
        kernel_name="python3",
        record_timing=False,
        resources={"metadata": {"path": str(HERE)}},
    ).execute()
    return nb


def write(name: str, nb) -> bool:
    """Write ``nb`` over the committed copy unless it is the same; whether it was written."""
    path = HERE / f"{name}.ipynb"
    text = nbformat.writes(nb) + "\n"
    if path.is_file() and path.read_text(encoding="utf-8") == text:
        return False
    replace_atomically(path, text.encode("utf-8"))  # a reader never sees half a notebook
    return True


NOTEBOOKS = {
    "01_derivation": DERIVATION,
    "02_symbolic_vs_numeric": SYMBOLIC_VS_NUMERIC,
    "03_experiments": EXPERIMENTS,
    "04_new_system": NEW_SYSTEM,
}

if __name__ == "__main__":
    for name, cells in NOTEBOOKS.items():
        print(f"{name}: {'rewritten' if write(name, build(name, cells)) else 'unchanged'}")
