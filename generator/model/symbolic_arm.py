"""Per-arm kinematics and dynamics in CasADi SX, derived by recursive algorithms on symbols.

For arm i (docs/model.md#arm-dynamics): D_i(θ_i) θ̈_i + E_i(θ_i, θ̇_i) = τ_i − J_iᵀ f_hi.

* hand pose and geometric Jacobian J_i (world-aligned [v; ω] at the hand origin) by forward
  kinematics;
* J̇_i θ̇_i, the classical acceleration of the hand at θ̈ = 0, from the forward pass of
  Newton–Euler;
* E_i by recursive Newton–Euler (Luh, Walker & Paul) at θ̈ = 0, gravity as a base acceleration;
* D_i column by column from unit joint accelerations, only on and below the diagonal (the
  upper triangle is the same expressions by symmetry), plus the rotor inertia on the diagonal.

Everything is expressed in joint frames, and each joint's transform is applied as its constant
placement (exact 0 / ±1 entries for DH twists of multiples of 90°, which CasADi folds away)
followed by the rotation about the joint axis, so sparsity survives. CasADi's CSE then shares
sines, cosines and every repeated product among the outputs of one Function.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..description.arm import ArmDescription, Joint

FRICTION_MODES = ("none", "exact", "smooth")


@dataclass(frozen=True)
class ArmModelOptions:
    """What the per-arm model includes."""

    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    """Gravity vector in the arm's base frame, m/s^2."""
    rotors: bool = True
    """Add the rotor inertia G^2 J_m (armature) to the diagonal of D."""
    friction: str = "none"
    """"none"; "exact": viscous + Coulomb with the sign of θ̇ (zero at rest); "smooth": the
    Coulomb level times tanh(θ̇ / smooth_width), one-sided so that Tc+ and Tc- are kept."""
    smooth_width: float = 0.01
    """Joint velocity (rad/s or m/s) over which smooth Coulomb friction reaches tanh(1) = 76% of
    its level."""

    def __post_init__(self):
        if self.friction not in FRICTION_MODES:
            raise ValueError(f"friction must be one of {FRICTION_MODES}, got {self.friction!r}")
        if not self.smooth_width > 0:
            raise ValueError(f"smooth_width must be positive, got {self.smooth_width}")
        if len(self.gravity) != 3:
            raise ValueError("gravity must have 3 components")


def _joint_rotation(joint: Joint, c: ca.SX, s: ca.SX) -> ca.SX:
    """Rotation of a revolute joint by the angle with cosine c and sine s: c I + s [k]× +
    (1 − c) k kᵀ, written out exactly for an axis along ±x, ±y or ±z (entries c, ±s, 1 and
    structural zeros, so no 1 − c is formed)."""
    k = np.asarray(joint.axis, dtype=float)
    big = np.flatnonzero(np.abs(k) > 0)
    if len(big) == 1 and abs(abs(k[big[0]]) - 1.0) == 0.0:
        i = int(big[0])
        j, m = (i + 1) % 3, (i + 2) % 3
        sign = float(np.sign(k[i]))
        rot = ca.SX(3, 3)
        rot[i, i] = 1
        rot[j, j], rot[m, m] = c, c
        rot[j, m], rot[m, j] = (-s, s) if sign > 0 else (s, -s)
        return rot
    kx = ca.DM([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return c * ca.DM.eye(3) + s * kx + (1 - c) * ca.DM(np.outer(k, k))


def trig_size(arm: ArmDescription) -> int:
    """Length of ``joint_trig``: two per revolute joint, one per prismatic joint."""
    return sum(2 if j.kind == "revolute" else 1 for j in arm.joints)


def joint_trig(arm: ArmDescription, q) -> ca.SX:
    """What the joint transforms need of q, one sin/cos pair per joint: [cos q_k, sin q_k] for
    a revolute joint, q_k for a prismatic one, in joint order."""
    out = []
    for k, joint in enumerate(arm.joints):
        out += [ca.cos(q[k]), ca.sin(q[k])] if joint.kind == "revolute" else [q[k]]
    return ca.vertcat(*out)


class _Chain:
    """Joint transforms of one arm at symbolic q (or at given ``joint_trig`` values, so that a
    kernel fed with stored sines and cosines computes none), shared by every algorithm below."""

    def __init__(self, arm: ArmDescription, q: ca.SX | None = None, trig: ca.SX | None = None):
        self.arm = arm
        self.trig = joint_trig(arm, q) if trig is None else trig
        self.rp, self.pp, self.rq, self.pq, self.axis = [], [], [], [], []
        t = 0
        for joint in arm.joints:
            self.rp.append(ca.DM(joint.placement[:3, :3]))
            self.pp.append(ca.DM(joint.placement[:3, 3]))
            self.axis.append(ca.DM(joint.axis))
            if joint.kind == "revolute":
                self.rq.append(_joint_rotation(joint, self.trig[t], self.trig[t + 1]))
                self.pq.append(ca.DM.zeros(3))
                t += 2
            else:
                self.rq.append(ca.DM.eye(3))
                self.pq.append(ca.DM(joint.axis) * self.trig[t])
                t += 1

    def down(self, k: int, x_parent: ca.SX) -> ca.SX:
        """A vector of the parent frame expressed in joint frame k: Rq_kᵀ R_p,kᵀ x."""
        return ca.mtimes(self.rq[k].T, ca.mtimes(self.rp[k].T, x_parent))

    def up(self, k: int, x_child: ca.SX) -> ca.SX:
        """A vector of joint frame k expressed in its parent frame: R_p,k Rq_k x."""
        return ca.mtimes(self.rp[k], ca.mtimes(self.rq[k], x_child))

    def origin(self, k: int) -> ca.SX:
        """Origin of joint frame k in its parent frame."""
        return self.pp[k] + ca.mtimes(self.rp[k], self.pq[k])


def _inertia_about_origin(joint: Joint) -> tuple[float, np.ndarray, np.ndarray]:
    link = joint.link
    c = link.com
    cx = np.array([[0, -c[2], c[1]], [c[2], 0, -c[0]], [-c[1], c[0], 0]])
    return link.mass, link.mass * c, link.inertia - link.mass * cx @ cx


def _velocity_wrench(joint: Joint, w):
    """The velocity part of the link's wrench about its joint-frame origin: [ω × (ω × h);
    ω × (I_O ω)] (h = m c, I_O the inertia about the origin)."""
    _, h, io = _inertia_about_origin(joint)
    h, io = ca.DM(h), ca.DM(io)
    return ca.cross(w, ca.cross(w, h)), ca.cross(w, ca.mtimes(io, w))


def _link_wrench(joint: Joint, w, wd, vd):
    """Newton–Euler wrench [F; N] of the link about its joint-frame origin (``w`` None: at
    rest, no velocity part)."""
    m, h, io = _inertia_about_origin(joint)
    h, io = ca.DM(h), ca.DM(io)
    f = m * vd + ca.cross(wd, h)
    n = ca.mtimes(io, wd) + ca.cross(h, vd)
    if w is not None:
        fv, nv = _velocity_wrench(joint, w)
        f, n = f + fv, n + nv
    return f, n


def forward_kinematics(chain: _Chain) -> tuple[list, list]:
    """World rotation and origin of every joint frame (after its motion) and of the hand."""
    rot, pos = [], []
    r, p = ca.DM.eye(3), ca.DM.zeros(3)
    for k in range(chain.arm.n):
        p = p + ca.mtimes(r, chain.origin(k))
        r = ca.mtimes(ca.mtimes(r, chain.rp[k]), chain.rq[k])
        rot.append(r)
        pos.append(p)
    tool = chain.arm.tool
    rot.append(ca.mtimes(r, ca.DM(tool[:3, :3])))
    pos.append(p + ca.mtimes(r, ca.DM(tool[:3, 3])))
    return rot, pos


def geometric_jacobian(chain: _Chain, rot: list, pos: list) -> ca.SX:
    """J_i: world-aligned [v; ω] of the hand origin per unit joint rate."""
    cols = []
    p_hand = pos[-1]
    for k, joint in enumerate(chain.arm.joints):
        z = ca.mtimes(rot[k], chain.axis[k])
        if joint.kind == "revolute":
            cols.append(ca.vertcat(ca.cross(z, p_hand - pos[k]), z))
        else:
            cols.append(ca.vertcat(z, ca.DM.zeros(3)))
    return ca.horzcat(*cols)


def newton_euler_forward(chain: _Chain, qd, qdd, base_acc):
    """Angular velocity, angular acceleration and origin acceleration of every joint frame, in
    that frame (Luh–Walker–Paul forward recursion). ``qd`` None means at rest."""
    w, wd, vd = ca.DM.zeros(3), ca.DM.zeros(3), ca.DM(base_acc)
    out = []
    for k, joint in enumerate(chain.arm.joints):
        p = chain.origin(k)
        vd_parent = vd + ca.cross(wd, p)
        if qd is not None:
            vd_parent = vd_parent + ca.cross(w, ca.cross(w, p))
        vd = chain.down(k, vd_parent)
        w_in = chain.down(k, w) if qd is not None else None
        wd = chain.down(k, wd)
        a = chain.axis[k]
        if joint.kind == "revolute":
            if qd is not None:
                w = w_in + a * qd[k]
                wd = wd + ca.cross(w_in, a * qd[k])
            if qdd is not None:
                wd = wd + a * qdd[k]
        else:
            if qd is not None:
                w = w_in
                vd = vd + 2 * ca.cross(w, a * qd[k])
            if qdd is not None:
                vd = vd + a * qdd[k]
        out.append((w if qd is not None else None, wd, vd))
    return out


def link_wrenches(chain: _Chain, motion, first: int = 0) -> list:
    """Each link's Newton–Euler wrench (``_link_wrench``) from its motion, links ``first`` ..
    n−1."""
    return [_link_wrench(chain.arm.joints[first + i], *m) for i, m in enumerate(motion)]


def newton_euler_backward(chain: _Chain, wrenches, first: int = 0, tip=None) -> list:
    """Joint forces from link wrenches (backward recursion), for joints ``first`` .. n−1.
    ``tip``: the wrench [f; m] the last link exerts on what it holds, about its frame's origin
    in its axes (None: free)."""
    n = chain.arm.n
    f_child = n_child = None
    tau = [None] * n
    for k in range(n - 1, first - 1, -1):
        joint = chain.arm.joints[k]
        f, m = wrenches[k - first]
        if k == n - 1 and tip is not None:
            f, m = f + tip[0], m + tip[1]
        if f_child is not None:
            f_up = chain.up(k + 1, f_child)
            f = f + f_up
            m = m + chain.up(k + 1, n_child) + ca.cross(chain.origin(k + 1), f_up)
        f_child, n_child = f, m
        axis = chain.axis[k]
        tau[k] = ca.dot(axis, m if joint.kind == "revolute" else f)
    return tau


def mass_matrix_columns(chain: _Chain) -> ca.SX:
    """D from unit accelerations of each joint j, rows k >= j only (then mirrored)."""
    n = chain.arm.n
    d = ca.SX.zeros(n, n)
    for j in range(n):
        joint = chain.arm.joints[j]
        a = chain.axis[j]
        wd, vd = (a, ca.DM.zeros(3)) if joint.kind == "revolute" else (ca.DM.zeros(3), a)
        motion = [(None, wd, vd)]
        for k in range(j + 1, n):
            vd = chain.down(k, vd + ca.cross(wd, chain.origin(k)))
            wd = chain.down(k, wd)
            motion.append((None, wd, vd))
        tau = newton_euler_backward(chain, link_wrenches(chain, motion, first=j), first=j)
        for k in range(j, n):
            d[k, j] = tau[k]
            d[j, k] = tau[k]
    return d


def tool_wrench(arm: ArmDescription, f_hand) -> tuple:
    """The wrench [f; m] the hand exerts at O_h in hand axes, as the last joint frame's tip
    wrench of ``newton_euler_backward`` (about that frame's origin, in its axes)."""
    rt, pt = ca.DM(arm.tool[:3, :3]), ca.DM(arm.tool[:3, 3])
    f = ca.mtimes(rt, f_hand[:3])
    return f, ca.mtimes(rt, f_hand[3:]) + ca.cross(pt, f)


BIAS_ROWS = 12
"""Rows per link of ``bias_state``: ω̇⁰ (3), v̇⁰ (3), the velocity wrench (6)."""


def bias_state(chain: _Chain, motion) -> ca.SX:
    """The first half of recursive Newton–Euler split at its linearity in q̈, from the forward
    pass at q̈ = 0 with gravity (``motion``): per link, as the columns of a 12 x n matrix, the
    angular and origin accelerations ω̇⁰, v̇⁰ and the velocity wrench (``_velocity_wrench``),
    all in the link's frame. ``accelerated_torque`` completes it for any q̈."""
    cols = [
        ca.vertcat(wd, vd, *_velocity_wrench(joint, w))
        for joint, (w, wd, vd) in zip(chain.arm.joints, motion, strict=True)
    ]
    return ca.horzcat(*cols)


def accelerated_torque(chain: _Chain, bias, qdd, options, tip=None) -> ca.SX:
    """τ = D q̈ + E − friction + J_nᵀ tip: the second half of the split recursion
    (docs/model.md#arm-dynamics). ``bias`` is ``bias_state`` (12 x n); the forward pass here
    starts from rest without gravity, so it carries only q̈, its accelerations are added to the
    stored ones, and one link wrench and one backward pass per link follow. The split costs
    the separate propagation of q̈ (about a fifth of a fused pass) and buys that the step can
    solve for q̈ between the halves, with b from the first. Rotor inertia G² J_m q̈ is added
    when ``options.rotors``; friction (a function of q̇ alone) is not."""
    motion = newton_euler_forward(chain, None, qdd, ca.DM.zeros(3))
    wrenches = []
    for k, (joint, (_, wd, vd)) in enumerate(zip(chain.arm.joints, motion, strict=True)):
        col = bias[:, k]
        f, m = _link_wrench(joint, None, col[0:3] + wd, col[3:6] + vd)
        wrenches.append((f + col[6:9], m + col[9:12]))
    tau = ca.vertcat(*newton_euler_backward(chain, wrenches, tip=tip))
    if options.rotors:
        tau = tau + rotor_inertia(chain.arm) * qdd
    return tau


def rotor_inertia(arm: ArmDescription) -> ca.DM:
    """Each joint's rotor inertia G² J_m (its armature), n x 1."""
    return ca.DM([j.armature for j in arm.joints])


def friction_bias(arm: ArmDescription, qd: ca.SX, options: ArmModelOptions) -> ca.SX:
    """The friction part of E (the negative of the friction torque)."""
    terms = []
    for k, joint in enumerate(arm.joints):
        v = qd[k]
        pos, neg = joint.coulomb
        if options.friction == "exact":
            coul = pos * (v > 0) + neg * (v < 0)
        else:
            wdt = options.smooth_width
            coul = pos * ca.tanh(ca.fmax(v, 0) / wdt) - neg * ca.tanh(ca.fmin(v, 0) / wdt)
        terms.append(joint.viscous * v + coul)
    return ca.vertcat(*terms)


class SymbolicArm:
    """CasADi Functions of one arm type (docs/model.md#arm-dynamics).

    ``fk(q) -> T`` (4x4 hand pose in the base frame), ``jacobian(q) -> J`` (6 x n),
    ``Jdot_qdot(q, qd) -> J̇θ̇`` (6), ``mass_matrix(q) -> D`` (n x n), ``bias(q, qd) -> E`` (n),
    ``dynamics(q, qd) -> (D, E)``, ``bundle(q, qd) -> (T, J, J̇θ̇, D, E)`` and
    ``inverse_dynamics(q, qd, qdd) -> τ = D q̈ + E`` (n), all built with CSE.

    ``inverse_dynamics`` is one fused recursive Newton–Euler pass. The control step uses the
    same recursion split at its linearity in q̈ (``bias_state`` then ``accelerated_torque``):
    ``expressions`` holds ``trig`` (``joint_trig``), ``bias_state`` (12 x n) and ``friction``,
    and ``rnea(trig, bias_state, qdd, f_h) -> τ`` is the second half as a Function of them
    (τ = D q̈ + E − friction + J_iᵀ R_h f_h, with f_h the hand's wrench on what it holds, hand
    axes, at O_hi).
    """

    def __init__(
        self,
        arm: ArmDescription,
        options: ArmModelOptions = ArmModelOptions(),
        name: str | None = None,
    ):
        self.arm, self.options = arm, options
        self.name = name or arm.name
        n = arm.n
        q, qd = ca.SX.sym("q", n), ca.SX.sym("qd", n)
        self.q, self.qd = q, qd
        chain = _Chain(arm, q)
        rot, pos = forward_kinematics(chain)
        pose = ca.vertcat(ca.horzcat(rot[-1], pos[-1]), ca.DM([[0, 0, 0, 1]]))
        jac = geometric_jacobian(chain, rot, pos)
        g = np.asarray(options.gravity, dtype=float)
        motion = newton_euler_forward(chain, qd, None, -g)
        fric = friction_bias(arm, qd, options) if options.friction != "none" else ca.SX(n, 1)
        bias = ca.vertcat(*newton_euler_backward(chain, link_wrenches(chain, motion))) + fric
        w, wd, vd = motion[-1]
        pt = ca.DM(arm.tool[:3, 3])
        # Hand acceleration at θ̈ = 0 from the gravity-loaded pass: its base acceleration −g
        # reaches the hand unchanged in world axes, so adding g back removes it.
        acc_n = vd + ca.cross(wd, pt) + ca.cross(w, ca.cross(w, pt))
        r_n = rot[-2]
        jdqd = ca.vertcat(ca.mtimes(r_n, acc_n) + ca.DM(g), ca.mtimes(r_n, wd))
        mass = mass_matrix_columns(chain)
        if options.rotors:
            mass = mass + ca.diag(rotor_inertia(arm))
        self.expressions = dict(
            T=pose,
            J=jac,
            Jdot_qdot=jdqd,
            D=mass,
            E=bias,
            trig=chain.trig,
            bias_state=bias_state(chain, motion),
            friction=fric,
        )
        opts = {"cse": True}
        nm = self.name
        # the second half of the split recursion on its own symbols (what the step stores)
        trig_s, b_s = ca.SX.sym("trig", trig_size(arm)), ca.SX.sym("bias_state", BIAS_ROWS, n)
        qdd, f_h = ca.SX.sym("qdd", n), ca.SX.sym("f_h", 6)
        tau = accelerated_torque(_Chain(arm, trig=trig_s), b_s, qdd, options, tool_wrench(arm, f_h))
        self.rnea = ca.Function(
            f"{nm}_rnea",
            [trig_s, b_s, qdd, f_h],
            [tau],
            ["trig", "bias_state", "qdd", "f_h"],
            ["tau"],
            opts,
        )
        # the whole recursion fused (one forward pass with q̇ and q̈), for users: the cheapest
        # single inverse dynamics
        fused = newton_euler_forward(chain, qd, qdd, -g)
        tau_id = ca.vertcat(*newton_euler_backward(chain, link_wrenches(chain, fused))) + fric
        if options.rotors:
            tau_id = tau_id + rotor_inertia(arm) * qdd
        self.inverse_dynamics = ca.Function(
            f"{nm}_inverse_dynamics", [q, qd, qdd], [tau_id], ["q", "qd", "qdd"], ["tau"], opts
        )
        self.fk = ca.Function(f"{nm}_fk", [q], [pose], ["q"], ["T"], opts)
        self.jacobian = ca.Function(f"{nm}_jacobian", [q], [jac], ["q"], ["J"], opts)
        self.Jdot_qdot = ca.Function(
            f"{nm}_Jdot_qdot", [q, qd], [jdqd], ["q", "qd"], ["Jdot_qdot"], opts
        )
        self.mass_matrix = ca.Function(f"{nm}_mass_matrix", [q], [mass], ["q"], ["D"], opts)
        self.bias = ca.Function(f"{nm}_bias", [q, qd], [bias], ["q", "qd"], ["E"], opts)
        self.dynamics = ca.Function(
            f"{nm}_dynamics", [q, qd], [mass, bias], ["q", "qd"], ["D", "E"], opts
        )
        self.bundle = ca.Function(
            f"{nm}_bundle",
            [q, qd],
            [pose, jac, jdqd, mass, bias],
            ["q", "qd"],
            ["T", "J", "Jdot_qdot", "D", "E"],
            opts,
        )


def symbolic_arm(arm: ArmDescription, options: ArmModelOptions = ArmModelOptions()) -> SymbolicArm:
    """The CasADi model of one arm (see ``SymbolicArm``)."""
    return SymbolicArm(arm, options)


def operation_count(f: ca.Function) -> int:
    """Arithmetic operations of a Function: the instructions of its SX form (an MX Function is
    expanded, its calls inlined) less inputs, outputs and constants (which cost no
    arithmetic). For an MX Function that is the *folded* count: constants fed to a called
    kernel (an arm's geometry) fold into its arithmetic, which the emitted C, calling the one
    shared kernel, does not do; ``operations.executed_operation_count`` counts that C."""
    if f.is_a("MXFunction"):
        f = f.expand()
    skip = {ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST, ca.OP_PARAMETER}
    return sum(1 for k in range(f.n_instructions()) if f.instruction_id(k) not in skip)


WRIST_TOLERANCE = 1e-9
"""How far (m) the last three joint axes may pass from one common point for the arm to count as
having a spherical wrist (at three configurations)."""


def wrist_centre(arm_model: SymbolicArm) -> np.ndarray | None:
    """The point where the last three joint axes of a six-joint arm meet, in hand-frame
    coordinates (fixed in the hand), or None when they do not meet (or the arm is not 6R at
    the wrist). At that point the hand Jacobian is block lower-triangular, J_c = [[A, 0],
    [B, C]] with 3 x 3 blocks, so J_c⁻¹ y takes two 3 x 3 solves instead of a 6 x 6 one.

    Found from the Jacobian itself: a point c = p_h + d lies on the axis of revolute joint k
    iff the velocity of c due to joint k, J_v,k + z_k × d, vanishes; d solves those nine
    equations for k = 4, 5, 6 by least squares, and must satisfy them to WRIST_TOLERANCE."""
    arm = arm_model.arm
    if arm.n != 6 or any(j.kind != "revolute" for j in arm.joints[3:]):
        return None
    rng = np.random.default_rng(0)
    found = []
    for _ in range(3):
        q = rng.uniform(np.maximum(arm.lower, -np.pi), np.minimum(arm.upper, np.pi))
        jac = np.array(arm_model.jacobian(q))
        rot = np.array(arm_model.fk(q))[:3, :3]
        a = np.vstack([-_skew_np(jac[3:, k]) for k in range(3, 6)])  # −z_k × d = J_v,k
        rhs = np.concatenate([jac[:3, k] for k in range(3, 6)])
        d = np.linalg.lstsq(a, rhs, rcond=None)[0]
        if np.abs(a @ d - rhs).max() > WRIST_TOLERANCE:
            return None
        found.append(rot.T @ d)
    if max(np.abs(c - found[0]).max() for c in found) > WRIST_TOLERANCE:
        return None
    c = found[0]
    return np.where(np.abs(c) < WRIST_TOLERANCE, 0.0, c)


def _skew_np(v: np.ndarray) -> np.ndarray:
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
