"""What a Function executes, in arithmetic operations, as its generated C runs it.

``symbolic_arm.operation_count`` expands an MX Function to SX first: that inlines every call of
a shared per-arm kernel *and* folds the constants fed to it (an arm's base and grasp geometry)
into the kernel's arithmetic, which the emitted C does not do. That folded count is what a
fully specialised code would cost; ``executed_operation_count`` counts what the emitted C runs:
each call as its callee's whole executed count, the MX graph's own arithmetic by its nonzeros.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .symbolic_arm import operation_count

_FREE = frozenset(
    {
        ca.OP_INPUT,
        ca.OP_OUTPUT,
        ca.OP_CONST,
        ca.OP_PARAMETER,
        ca.OP_ASSIGN,
        ca.OP_GETNONZEROS,
        ca.OP_SETNONZEROS,
        ca.OP_HORZCAT,
        ca.OP_VERTCAT,
        ca.OP_DIAGCAT,
        ca.OP_HORZSPLIT,
        ca.OP_VERTSPLIT,
        ca.OP_DIAGSPLIT,
        ca.OP_RESHAPE,
        ca.OP_TRANSPOSE,
        ca.OP_PROJECT,
        ca.OP_SPARSITY_CAST,
    }
)
"""MX nodes that only move numbers (inputs, outputs, constants, assignments, indexing,
concatenation, splits, reshapes, transposes, densifying projections): copies in the C, no
arithmetic."""

_OP_NAMES = {getattr(ca, k): k for k in dir(ca) if k.startswith("OP_")}


def _mtimes_products(x: ca.Sparsity, y: ca.Sparsity) -> int:
    """Scalar products of x y over the structural nonzeros: Σ_k nnz(x[:, k]) nnz(y[k, :])."""
    cols = np.diff(np.asarray(x.colind()))
    rows = np.bincount(np.asarray(y.row(), dtype=int), minlength=y.size1())
    return int(cols @ rows)


def executed_operation_count(f: ca.Function) -> int:
    """Arithmetic operations one evaluation of ``f``'s generated C executes.

    An SX Function: its instructions less inputs, outputs and constants (``operation_count``).
    An MX Function, instruction by instruction (``n_instructions``, ``instruction_MX``):

    * a call (OP_CALL): the called Function's own executed count, recursively, once per call,
      with its inputs as run-time values (a constant argument is not folded into the callee,
      since the emitted C passes it to the one shared kernel);
    * an elementwise unary or binary operation: one per nonzero of its output (the C loops
      over nonzeros; for dense operands that is the output's numel);
    * a matrix product z + x y (OP_MTIMES): a multiply and an add per scalar product of the
      structural nonzeros (CasADi's ``casadi_mtimes`` accumulates into z);
    * copies, concatenations, splits, indexing, reshapes, transposes and constants: nothing.

    Not counted: loop and call overhead, pointer arithmetic, the copies themselves. Any other
    MX node (a linear solve, a determinant, …) raises ValueError rather than being guessed."""
    if f.is_a("SXFunction"):
        return operation_count(f)
    if not f.is_a("MXFunction"):
        raise ValueError(f"{f.name()}: cannot count a {f.class_name()} (SX or MX Functions only)")
    total = 0
    for k in range(f.n_instructions()):
        op = f.instruction_id(k)
        if op in _FREE:
            continue
        node = f.instruction_MX(k)
        if op == ca.OP_CALL:
            total += executed_operation_count(node.which_function())
        elif op == ca.OP_MTIMES:
            total += 2 * _mtimes_products(node.dep(1).sparsity(), node.dep(2).sparsity())
        elif node.is_unary() or node.is_binary():
            total += node.nnz()
        else:
            raise ValueError(
                f"{f.name()}: cannot count the MX operation {_OP_NAMES.get(op, op)} "
                "(executed_operation_count knows calls, elementwise operations and products)"
            )
    return total
