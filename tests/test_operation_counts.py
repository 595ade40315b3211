"""``executed_operation_count`` counts what the emitted C executes, checked by numbers it does not
produce: hand counts of small Functions, and the arithmetic operators of the committed generated
C of the dual PUMA (``generated/``, kept fresh by test_codegen's
``test_committed_generated_folder_is_fresh``), read by regular expressions and followed through
its calls."""

from __future__ import annotations

import re

import casadi as ca
import pytest

from generator.description.system import load_system
from generator.model.operations import executed_operation_count
from generator.model.symbolic_arm import operation_count
from generator.model.symbolic_system import SymbolicSystem

from helpers import GENERATED, ROOT

SYSTEM = "dual_puma560_rod"


def test_constant_inputs_are_not_folded_into_the_callee():
    """An SX kernel x c + c c (3 operations: two products, one sum) called from MX with c = 2:
    the call executes all 3; expanded, c c folds to 4 and only 2 remain."""
    x, c = ca.SX.sym("x"), ca.SX.sym("c")
    kernel = ca.Function("kernel", [x, c], [x * c + c * c])
    xm = ca.MX.sym("x")
    caller = ca.Function("caller", [xm], [kernel(xm, 2.0)])
    assert operation_count(kernel) == 3
    assert executed_operation_count(caller) == 3
    assert operation_count(caller) == 2  # the folded count: what a specialised code would cost
    twice = ca.Function("twice", [xm], [kernel(xm, 2.0) + kernel(xm, 3.0)])
    assert executed_operation_count(twice) == 3 + 3 + 1  # each call, and the MX sum


def test_mx_arithmetic_counts_nonzeros_and_products():
    """Elementwise MX operations cost one per output nonzero; a product one multiply and one
    add per scalar product; concatenation, indexing and transposes nothing."""
    a, v = ca.MX.sym("a", 3, 3), ca.MX.sym("v", 3)
    f = ca.Function("f", [a, v], [ca.mtimes(a, v) - v, ca.vertcat(v[0], a.T[1, :].T)])
    assert executed_operation_count(f) == 2 * 9 + 3
    low = ca.MX.sym("low", ca.Sparsity.lower(3))  # lower triangular: 6 products, not 9
    assert executed_operation_count(ca.Function("g", [low, v], [ca.mtimes(low, v)])) == 2 * 6
    diag = ca.MX.sym("d", ca.Sparsity.diag(3))  # CasADi makes this 3 elementwise products
    assert executed_operation_count(ca.Function("g", [diag, v], [ca.mtimes(diag, v)])) == 3


def test_uncountable_mx_operation_is_refused():
    """A node whose C cost this count does not model is an error, not a guess."""
    a, b = ca.MX.sym("a", 3, 3), ca.MX.sym("b", 3)
    with pytest.raises(ValueError, match="cannot count the MX operation OP_SOLVE"):
        executed_operation_count(ca.Function("h", [a, b], [ca.solve(a, b)]))
    x = ca.SX.sym("x")
    kernel = ca.Function("k", [x], [2 * x])
    with pytest.raises(ValueError, match="cannot count a Map"):
        executed_operation_count(kernel.map(4))


# -- the generated C, read independently ---------------------------------------------------

_FUNCTION = re.compile(
    r"^/\* (\w+):\(.*?\*/\nstatic int (casadi_f\d+)\(.*?\{\n(.*?)^\}", re.M | re.S
)
_CONSTANT = re.compile(r"-?\w+_C\([^)]*\)")  # a literal, possibly negative: no arithmetic
_SCALAR = re.compile(r"^\s*a\d+=(.*);$", re.M)  # SX code: one statement per instruction
_LOOP = re.compile(r"^\s*for \(i=0, [^;]*; i<(\d+); \+\+i\) (.*);$", re.M)  # MX elementwise
_CALL = re.compile(r"\b(casadi_f\d+)\(arg1")
# One token per operation: a ternary on a test against 0 (if_else_zero, not), a comparison, a
# logical or arithmetic operator (compound assignments included), a libm or CasADi helper call.
_OPERATOR = re.compile(
    r"[!=]=0\?|[<>]=?|==|!=|&&|\|\||[-+*/]=?|\b\w+_MATH\(\w+\)|casadi_(?:sq|fabs|fmax|fmin|sign)\("
)
_POINTERS = ("(*rr++)", "(*cr++)", "(*cs++)")  # the MX loops' cursors, not arithmetic


def _operators(statement: str) -> int:
    statement = _CONSTANT.sub("K", statement)
    for p in _POINTERS:
        statement = statement.replace(p, "X")
    return len(_OPERATOR.findall(statement))


class GeneratedC:
    """The arithmetic of each CasADi function in a generated source, through its calls."""

    def __init__(self, text: str):
        found = _FUNCTION.findall(text)
        self.symbol = {name: sym for name, sym, _ in found}
        self.body = {sym: body for _, sym, body in found}
        self._memo: dict[str, int] = {}

    def count(self, name: str) -> int:
        return self._count(self.symbol[name])

    def _count(self, sym: str) -> int:
        if sym not in self._memo:
            b = self.body[sym]
            n = sum(_operators(s) for s in _SCALAR.findall(b))
            n += sum(int(trips) * _operators(s) for trips, s in _LOOP.findall(b))
            n += sum(self._count(c) for c in _CALL.findall(b))
            self._memo[sym] = n
        return self._memo[sym]


@pytest.fixture(scope="module")
def dual():
    source = (GENERATED / SYSTEM / f"{SYSTEM}.c").read_text()
    return SymbolicSystem(load_system(SYSTEM)), GeneratedC(source)


def test_shared_kernel_count_is_its_c(dual):
    """The per-arm arm0_measure executes the shared puma560_step_measure with the arm's geometry
    as a run-time input: its count is the kernel's C, not the folded count."""
    model, c = dual
    arm0 = model.arm_split[0]["measure"]
    assert executed_operation_count(arm0) == c.count("puma560_step_measure")
    assert executed_operation_count(arm0) > operation_count(arm0)  # the folded count is lower


@pytest.mark.parametrize(
    "function",
    ["measure", "control", "couple", "couple_control", "arm0_measure", "arm0_torque", "arm1_rnea"],
)
def test_step_counts_are_the_c(dual, function):
    """The step's emitted functions, their calls followed in the C text. Exact: every SX
    instruction is one C statement with one operator, every MX elementwise node one loop."""
    model, c = dual
    f = getattr(model, function, None)
    if f is None:
        i, kind = function[3:].split("_", 1)
        f = model.arm_split[int(i)][kind]
    assert executed_operation_count(f) == c.count(f"{SYSTEM}_{function}_casadi")


_BOARD_ROW = re.compile(r"^\| (\d) \| ([\d ]+) \| ([\d ]+) \(([\d +]+)\) \| (\d+) % \|$", re.M)


def test_readme_per_board_table_is_the_executed_count():
    """README's split-mode table (dual, triple, quad PUMA presets) states executed counts."""
    rows = _BOARD_ROW.findall((ROOT / "README.md").read_text())
    systems = {2: "dual_puma560_rod", 3: "triple_puma560_plate", 4: "quad_puma560_plate"}
    assert [int(r[0]) for r in rows] == list(systems)
    for r, single, board, parts, share in rows:
        m = SymbolicSystem(load_system(systems[int(r)]))
        arm = m.arm_split[0]
        want = [arm["measure"], m.couple, m.couple_control, arm["torque"]]
        want = [executed_operation_count(f) for f in want]
        total = executed_operation_count(m.measure) + executed_operation_count(m.control)
        assert [int(p.replace(" ", "")) for p in parts.split(" + ")] == want
        assert int(board.replace(" ", "")) == sum(want)
        assert int(single.replace(" ", "")) == total
        assert int(share) == round(100 * sum(want) / total)
