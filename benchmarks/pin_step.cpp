// pin_step.cpp: the per-arm part of the control law written directly with Pinocchio's C++ API,
// for the contestant "pin_step" of `multiarm bench` (issue 29, item 1).
//
// The runtime's ctrl_step (unchanged) runs on a generated folder <prefix>_pin whose measure,
// control and control_dls are those of bench_pin_step.c: they call the functions below for
// every arm and the folder's own object level (couple, couple_control: the generated step's
// code) in between. Per arm, in the arm's base frame (the model file's Pinocchio model, gravity
// in the base frame):
//   measure: forwardKinematics(q, v, 0), updateFramePlacement (hand), computeJointJacobians +
//            getFrameJacobian (LOCAL_WORLD_ALIGNED), getFrameClassicalAcceleration (J̇θ̇); then
//            in Eigen what the object level needs (p_bi, R_bi, s_bi, f_bi, the manipulability
//            |det J_i|, docs/model.md#control-step-measure-and-control) and the arm's terms
//            for control (J_i in world axes, the inverses of its 3 x 3 blocks at the wrist
//            centre, the sticks, the tip bias b_i);
//   control: θ̈* = J_bi⁻¹ (w_p,i − b_i) = J_i⁻¹ D(l_i)ᵀ (w_p,i − b_i), at the wrist centre
//            c, where J_c = [[A, 0], [B, C]]: two 3 x 3 solves, as the generated step and the
//            composed one solve it (the strongest hand-written form: a 6 x 6 LU costs 1.6k
//            more instructions per arm); the damped path
//            J_iᵀ (J_i J_iᵀ + λ² I)⁻¹ D(l_i)ᵀ (w_p,i − b_i) by Cholesky; then
//            rnea(q, v, θ̈*) + J_biᵀ (m_x + n_r) = τ_p,i + τ_m,i and τ_f,i = J_biᵀ y_f,i, with
//            J_biᵀ y = J_iᵀ D(l_i)⁻¹ y: law (7) by one inverse dynamics per arm, as the
//            generated step forms it.
// Six-joint arms with a spherical wrist only (J_i square: no null space, so the posture term
// sigma does not enter); the wrist centre is found at load from Pinocchio's Jacobian (the
// point on the last three axes: J_v,k + ω_k × d = 0, k = 4, 5, 6, by least squares).
// Nothing allocates per call: the Data is the arm's and every Eigen object has a fixed size.
//
// Compiled once into libbench_pinstep.so with every template instantiated here at the bench's
// flags and hidden (pinstep.map exports only pinstep_*), like pinhdr, so it cannot interpose
// with the library build of pin_terms.cpp linked into the same harness.
#include <cmath>
#include <cstdio>
#include <exception>
#include <vector>

#include "bench.h"
#include "pin_model.hpp"

#include "pinocchio/algorithm/jacobian.hpp"
#include "pinocchio/algorithm/kinematics.hpp"

#define PINSTEP_API extern "C" __attribute__((visibility("default")))

namespace {

typedef Eigen::Matrix<double, 6, 6> Mat6;
typedef Eigen::Matrix<double, 6, 1> Vec6;

// The arm's terms, as measure writes them into the step terms and control reads them back.
enum {
  T_Q = 0,            // q (6)
  T_QD = T_Q + 6,     // v (6)
  T_J = T_QD + 6,     // J_i, world axes, hand origin (36, column-major)
  T_AI = T_J + 36,    // A⁻¹ (9): J_c = [[A, 0], [B, C]] at the wrist centre, world axes
  T_CI = T_AI + 9,    // C⁻¹ (9)
  T_BB = T_CI + 9,    // B (9)
  T_LC = T_BB + 9,    // l_c: wrist centre to O_a, world axes (3)
  T_L = T_LC + 3,     // l_i: hand origin to O_a, world axes (3)
  T_B = T_L + 3,      // tip bias b_i (6)
  T_SIZE = T_B + 6
};
static_assert(T_SIZE == PINSTEP_ARM_TERMS, "bench.h's PINSTEP_ARM_TERMS is the layout's size");

struct Arm {
  pinocchio::Model model;
  pinocchio::Data data;
  pinocchio::FrameIndex hand;
  Eigen::Matrix3d rb, rg;  // base rotation, grasp rotation (hand to object estimate)
  Eigen::Vector3d pb, lh;  // base position, hand origin to O_a in hand axes
  Eigen::Vector3d centre;  // hand origin to the wrist centre, hand axes
  Vec6 zero;
  Mat6 J;                  // the frame Jacobian, base axes (fixed size: no temporaries)
};

struct System {
  std::vector<Arm> arms;
};

// D(l)ᵀ y = [y_v + l × y_w; y_w] and D(l)⁻¹ y = [y_v; y_w + l × y_v] (docs/model.md#stick-maps).
inline Vec6 stick_t(const Eigen::Vector3d &l, const Vec6 &y) {
  Vec6 out;
  out << y.head<3>() + l.cross(y.tail<3>()), y.tail<3>();
  return out;
}
inline Vec6 stick_inv(const Eigen::Vector3d &l, const Vec6 &y) {
  Vec6 out;
  out << y.head<3>(), y.tail<3>() + l.cross(y.head<3>());
  return out;
}

inline Eigen::Matrix3d skew(const Eigen::Vector3d &v) {
  Eigen::Matrix3d m;
  m << 0, -v(2), v(1), v(2), 0, -v(0), -v(1), v(0), 0;
  return m;
}

// The wrist centre in hand axes (see the file's comment), or false when the last three axes
// do not meet, at a configuration away from the PUMA's singularities.
bool wrist_centre(Arm &a) {
  using namespace pinocchio;
  Vec6 q;
  q << 0.3, -0.7, 0.9, 0.4, 0.8, -0.5;
  computeFrameJacobian(a.model, a.data, q, a.hand, LOCAL_WORLD_ALIGNED, a.J);
  updateFramePlacement(a.model, a.data, a.hand);
  Eigen::Matrix<double, 9, 3> m;
  Eigen::Matrix<double, 9, 1> rhs;
  for (int k = 0; k < 3; ++k) {
    m.block<3, 3>(3 * k, 0) = -skew(a.J.col(3 + k).tail<3>());  // −ω_k × d = J_v,k
    rhs.segment<3>(3 * k) = a.J.col(3 + k).head<3>();
  }
  const Eigen::Vector3d d = m.colPivHouseholderQr().solve(rhs);
  if ((m * d - rhs).cwiseAbs().maxCoeff() > 1e-9) return false;
  a.centre = a.data.oMf[a.hand].rotation().transpose() * d;
  return true;
}

}  // namespace

PINSTEP_API void *pinstep_load(const char *path, char *err, int errlen) {
  try {
    bench_model::SystemModel s = bench_model::read_system(path);
    System *sys = new System;
    sys->arms.resize(static_cast<size_t>(s.r));
    for (int i = 0; i < s.r; ++i) {
      const bench_model::ArmModel &m = s.arms[static_cast<size_t>(i)];
      Arm &a = sys->arms[static_cast<size_t>(i)];
      if (m.model.nv != 6 || m.model.nq != 6) {
        delete sys;
        std::snprintf(err, static_cast<size_t>(errlen), "arm %d: pin_step needs six joints", i);
        return nullptr;
      }
      a.model = m.model;
      a.data = pinocchio::Data(a.model);
      a.hand = m.hand;
      a.rb = m.base.topLeftCorner<3, 3>();
      a.pb = m.base.topRightCorner<3, 1>();
      a.rg = m.grasp.topLeftCorner<3, 3>();
      a.lh = m.grasp.topRightCorner<3, 1>();
      a.zero.setZero();
      a.J.setZero();
      if (!wrist_centre(a)) {
        delete sys;
        std::snprintf(err, static_cast<size_t>(errlen), "arm %d: no spherical wrist", i);
        return nullptr;
      }
    }
    return sys;
  } catch (const std::exception &e) {
    std::snprintf(err, static_cast<size_t>(errlen), "%s", e.what());
    return nullptr;
  }
}

PINSTEP_API int pinstep_r(void *ctx) {
  return static_cast<int>(static_cast<System *>(ctx)->arms.size());
}

// Arm i's measure (see the file's comment): p_b (3), R_b (9), s_b (6), f_b (6), w (1) and its
// terms (PINSTEP_ARM_TERMS); f_h the hand's wrench in hand axes.
PINSTEP_API void pinstep_arm_measure(void *ctx, int i, const double *q_in, const double *qd_in,
                                     const double *f_h, double *p_b, double *R_b, double *s_b,
                                     double *f_b, double *w, double *terms) {
  using namespace pinocchio;
  Arm &a = static_cast<System *>(ctx)->arms[static_cast<size_t>(i)];
  const Eigen::Map<const Vec6> q(q_in), v(qd_in);
  forwardKinematics(a.model, a.data, q, v, a.zero);
  updateFramePlacement(a.model, a.data, a.hand);
  computeJointJacobians(a.model, a.data);
  Eigen::Map<Mat6> J(terms + T_J);
  getFrameJacobian(a.model, a.data, a.hand, LOCAL_WORLD_ALIGNED, a.J);  // base axes
  const Motion acc = getFrameClassicalAcceleration(a.model, a.data, a.hand, LOCAL_WORLD_ALIGNED);
  // into world axes
  const Eigen::Matrix3d r_h = a.rb * a.data.oMf[a.hand].rotation();
  const Eigen::Vector3d p_h = a.rb * a.data.oMf[a.hand].translation() + a.pb;
  J.topRows<3>() = a.rb * a.J.topRows<3>();
  J.bottomRows<3>() = a.rb * a.J.bottomRows<3>();
  const Eigen::Vector3d jdv = a.rb * acc.linear(), jdw = a.rb * acc.angular();
  const Eigen::Vector3d l = r_h * a.lh, d = r_h * a.centre;
  const Eigen::Vector3d vh = J.topRows<3>() * v, om = J.bottomRows<3>() * v;
  Eigen::Map<Eigen::Vector3d> pb_out(p_b), sv_out(s_b), sw_out(s_b + 3), fv_out(f_b),
      fm_out(f_b + 3);
  Eigen::Map<Eigen::Matrix3d> rb_out(R_b);
  pb_out = p_h + l;
  rb_out = r_h * a.rg;
  sv_out = vh - l.cross(om);  // J_bi θ̇ = [v_h − l × ω; ω]
  sw_out = om;
  const Eigen::Vector3d fv = r_h * Eigen::Map<const Eigen::Vector3d>(f_h);
  const Eigen::Vector3d fm = r_h * Eigen::Map<const Eigen::Vector3d>(f_h + 3);
  fv_out = fv;  // D(l) R_h f_h
  fm_out = fm - l.cross(fv);
  // the wrist centre's blocks: v_c = v_h + ω × d, so A = (J_v − [d]× J_ω)[:, :3], C = J_ω[:, 3:]
  const Eigen::Matrix3d A = J.topLeftCorner<3, 3>() - skew(d) * J.bottomLeftCorner<3, 3>();
  const Eigen::Matrix3d C = J.bottomRightCorner<3, 3>();
  Eigen::Map<Eigen::Matrix3d> ai_out(terms + T_AI), ci_out(terms + T_CI), bb_out(terms + T_BB);
  ai_out = A.inverse();
  ci_out = C.inverse();
  bb_out = J.bottomLeftCorner<3, 3>();
  *w = std::fabs(A.determinant() * C.determinant());
  // the arm's terms
  Eigen::Map<Vec6> q_out(terms + T_Q), v_out(terms + T_QD), b_out(terms + T_B);
  Eigen::Map<Eigen::Vector3d> lc_out(terms + T_LC), l_out(terms + T_L);
  q_out = q;
  v_out = v;
  lc_out = l - d;
  l_out = l;
  b_out << jdv + jdw.cross(l) + om.cross(om.cross(l)), jdw;
}

// Arm i's torques from its terms and the object level's w_p,i, y_f,i, m_x, n_r (see the file's
// comment): tau_pm = τ_p + τ_m and tau_f (6 each); damping NULL: the exact inverse.
PINSTEP_API void pinstep_arm_torque(void *ctx, int i, const double *terms, const double *w_p,
                                    const double *y_f, const double *m_x, const double *n_r,
                                    const double *damping, double *tau_pm, double *tau_f) {
  Arm &a = static_cast<System *>(ctx)->arms[static_cast<size_t>(i)];
  const Eigen::Map<const Vec6> q(terms + T_Q), v(terms + T_QD), b(terms + T_B);
  const Eigen::Map<const Mat6> J(terms + T_J);
  const Eigen::Map<const Eigen::Vector3d> l(terms + T_L), l_c(terms + T_LC);
  const Vec6 e = Eigen::Map<const Vec6>(w_p) - b;
  Vec6 qdd;
  if (damping) {
    const Mat6 gram = J * J.transpose() + (*damping) * (*damping) * Mat6::Identity();
    qdd = J.transpose() * gram.llt().solve(stick_t(l, e));
  } else {  // J_c θ̈* = D(l_c)ᵀ e: θ̈*_1..3 = A⁻¹ y_v, θ̈*_4..6 = C⁻¹ (y_w − B θ̈*_1..3)
    const Eigen::Map<const Eigen::Matrix3d> ai(terms + T_AI), ci(terms + T_CI), bb(terms + T_BB);
    const Vec6 y = stick_t(l_c, e);
    qdd.head<3>() = ai * y.head<3>();
    qdd.tail<3>() = ci * (y.tail<3>() - bb * qdd.head<3>());
  }
  const Eigen::VectorXd &tau = pinocchio::rnea(a.model, a.data, q, v, qdd);
  const Vec6 mn = Eigen::Map<const Vec6>(m_x) + Eigen::Map<const Vec6>(n_r);
  Eigen::Map<Vec6> pm_out(tau_pm), f_out(tau_f);
  pm_out = tau + J.transpose() * stick_inv(l, mn);
  f_out = J.transpose() * stick_inv(l, Eigen::Map<const Vec6>(y_f));
}
