// pin_terms.cpp: the Pinocchio C++ side of the benchmark (issue 7).
//
// The arm models are rebuilt here from the model files that generator/bench.py writes from the
// very pinocchio.Model objects generator/reference.py builds (joint types, joint placements,
// link inertias, armature, the hand frame, gravity in the arm's base frame), so both sides use
// the identical model; the harness checks the outputs against the generated C at every run.
//
// Per-arm bundle (hand pose, J_i, Jdot_i qd_i, D_i, E_i), three variants:
//   PIN_SEPARATE   crba + nonLinearEffects + forwardKinematics(q, v, 0) + updateFramePlacement
//                  + computeFrameJacobian + getFrameClassicalAcceleration (the per-quantity API)
//   PIN_ALL_TERMS  computeAllTerms (M, nle, joint Jacobians, kinematics with a = 0 in one pass)
//                  + updateFramePlacement + getFrameJacobian + getFrameClassicalAcceleration
//   PIN_TWO_PASS   crba in the WORLD convention + nonLinearEffects, the hand's placement,
//                  Jacobian and classical acceleration read from what they leave
//                  (bench_model::two_pass_bundle in pin_model.hpp: the fastest sequence)
// All copy the upper triangle of data.M to the lower one (crba fills only the upper).
//
// Per-arm dynamics alone (the "dynamics" group): crba + nonLinearEffects (D, E), and rnea
// (inverse dynamics at a given acceleration).
//
// System terms H, L, J, Jdot qd: the per-arm bundles above, then docs/model.md's block formulas in
// Eigen (symbolic_system.py's docstring states the same forms):
//   J_bi = D_bi^-T J_i,  b_i = [a + alpha x l + w x (w x l); alpha],  P_i = J_i^-1 D_bi^T
//   J     row a: J_bi / r;          row r_j: J_bi (d_ij - 1/r)
//   H     row i: [D_i P_i + J_bi^T M_a / r, D_i P_i (d_ij - d_ir)]
//   L     row i: E_i - D_i P_i b_i + J_bi^T N_a / r              (sigma = 0, six-joint arms)
//   Jdqd  U^T b: mean of b_i, then b_j - mean (j < r)
// with R_a one Karcher step over the arms' object orientations, M_a = diag(m I, R_a I R_a^T),
// N_a = [-m g; w_a x (I_a w_a)], w_a the mean hand angular velocity.
//
// Built twice (see bench.h): -DPIN_HDR gives pinhdr_*, otherwise pinlib_*.
#include "bench.h"

#include <cstdio>
#include <cstring>
#include <fstream>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "pin_model.hpp"

#include "pinocchio/algorithm/kinematics.hpp"
#include "pinocchio/algorithm/jacobian.hpp"
#include "pinocchio/algorithm/compute-all-terms.hpp"

#ifdef PIN_HDR
#define PINAPI(x) pinhdr_##x
#else
#define PINAPI(x) pinlib_##x
#endif
// The C API stays visible when the rest is compiled with -fvisibility=hidden.
#define PIN_EXPORT __attribute__((visibility("default")))

namespace {

using Eigen::Matrix3d;
using Eigen::MatrixXd;
using Eigen::Vector3d;
using Eigen::VectorXd;
typedef Eigen::Matrix<double, 6, 1> Vector6d;
typedef Eigen::Matrix<double, 6, 6> Matrix6d;
typedef Eigen::Matrix<double, 6, Eigen::Dynamic> Matrix6x;
typedef Eigen::Matrix<double, 3, Eigen::Dynamic> Matrix3x;
typedef Eigen::Ref<const VectorXd> CRef;

struct Arm {
  pinocchio::Model model;
  std::unique_ptr<pinocchio::Data> data;
  pinocchio::FrameIndex hand = 0;
  int n = 0;
  // mount in the world frame
  Matrix3d Rb, Rg;
  Vector3d pb, l_hand;
  // outputs of one bundle
  Matrix6x J;
  VectorXd zero;
  Eigen::Matrix4d T;
  Vector6d acc;
  MatrixXd D;
  VectorXd E;
  // composition scratch
  Matrix6x Jb, DPt;
  Matrix6d P;
  MatrixXd DP;
  Vector6d b;
  Vector3d w;
  Matrix3d Rbi;
};

struct System {
  std::string name;
  int r = 0, n = 0;
  Vector3d gravity;
  double mass = 0;
  Matrix3d inertia;
  std::vector<Arm> arms;
  std::vector<int> offset;
  MatrixXd H, J;
  VectorXd L, Jdqd;
  // per-arm output buffers for the batch loops
  double T[16], Jo[6 * 64], Jd[6], D[64 * 64], E[64];
};

void init_arm(bench_model::ArmModel &&m, Arm &a) {
  const Matrix3d Rb = m.base.topLeftCorner<3, 3>(), Rg = m.grasp.topLeftCorner<3, 3>();
  a.Rb = Rb;
  a.pb = m.base.topRightCorner<3, 1>();
  a.Rg = Rg;
  a.l_hand = m.grasp.topRightCorner<3, 1>();
  a.model = std::move(m.model);
  a.hand = m.hand;
  a.data.reset(new pinocchio::Data(a.model));
  a.n = a.model.nv;
  a.J = Matrix6x::Zero(6, a.n);
  a.zero = VectorXd::Zero(a.n);
  a.D = MatrixXd::Zero(a.n, a.n);
  a.E = VectorXd::Zero(a.n);
  a.Jb = Matrix6x::Zero(6, a.n);
  a.DP = MatrixXd::Zero(a.n, 6);
}

System *load_system(const std::string &path) {
  bench_model::SystemModel m = bench_model::read_system(path);
  std::unique_ptr<System> s(new System);
  s->name = m.name;
  s->r = m.r;
  s->n = m.n;
  s->gravity = m.gravity;
  s->mass = m.mass;
  s->inertia = m.inertia;
  s->arms.resize(s->r);
  int off = 0;
  for (int i = 0; i < s->r; ++i) {
    init_arm(std::move(m.arms[i]), s->arms[i]);
    s->offset.push_back(off);
    off += s->arms[i].n;
    if (s->arms[i].n > 64) throw std::runtime_error("arm with more than 64 joints");
  }
  s->H = MatrixXd::Zero(s->n, 6 * s->r);
  s->J = MatrixXd::Zero(6 * s->r, s->n);
  s->L = VectorXd::Zero(s->n);
  s->Jdqd = VectorXd::Zero(6 * s->r);
  return s.release();
}

// ---- the per-arm bundle --------------------------------------------------------------------

using bench_model::symmetrise;

// Computes into a.T, a.J, a.acc, a.D, a.E.
void bundle(Arm &a, int variant, const double *qp, const double *qdp) {
  using namespace pinocchio;
  Eigen::Map<const VectorXd> qm(qp, a.n), vm(qdp, a.n);
  const CRef q(qm), v(vm), zero(a.zero);
  Data &d = *a.data;
  if (variant == PIN_TWO_PASS) {
    bench_model::two_pass_bundle(a.model, d, a.hand, q, v, a.T, a.J, a.acc);
    a.D = d.M;
    a.E = d.nle;
    return;
  }
  if (variant == PIN_SEPARATE) {
    crba(a.model, d, q);
    symmetrise(d.M);
    nonLinearEffects(a.model, d, q, v);
    forwardKinematics(a.model, d, q, v, zero);
    updateFramePlacement(a.model, d, a.hand);
    computeFrameJacobian(a.model, d, q, a.hand, LOCAL_WORLD_ALIGNED, a.J);
  } else {
    computeAllTerms(a.model, d, q, v);
    symmetrise(d.M);
    updateFramePlacement(a.model, d, a.hand);
    getFrameJacobian(a.model, d, a.hand, LOCAL_WORLD_ALIGNED, a.J);
  }
  a.acc = getFrameClassicalAcceleration(a.model, d, a.hand, LOCAL_WORLD_ALIGNED).toVector();
  a.T = d.oMf[a.hand].toHomogeneousMatrix();
  a.D = d.M;
  a.E = d.nle;
}

// D (symmetrised) and E by crba + nonLinearEffects, or tau by rnea, into a.data.
void dynamics(Arm &a, int kind, const double *qp, const double *qdp, const double *qddp) {
  Eigen::Map<const VectorXd> q(qp, a.n), v(qdp, a.n);
  if (kind == PIN_DYN_ID) {
    pinocchio::rnea(a.model, *a.data, q, v, Eigen::Map<const VectorXd>(qddp, a.n));
    return;
  }
  pinocchio::crba(a.model, *a.data, q);
  symmetrise(a.data->M);
  pinocchio::nonLinearEffects(a.model, *a.data, q, v);
}

void copy_out(const Arm &a, double *T, double *J, double *Jdqd, double *D, double *E) {
  if (T) Eigen::Map<Eigen::Matrix4d>(T, 4, 4) = a.T;
  if (J) Eigen::Map<Matrix6x>(J, 6, a.n) = a.J;
  if (Jdqd) Eigen::Map<Vector6d>(Jdqd, 6) = a.acc;
  if (D) Eigen::Map<MatrixXd>(D, a.n, a.n) = a.D;
  if (E) Eigen::Map<VectorXd>(E, a.n) = a.E;
}

Matrix3d skew(const Vector3d &v) {
  Matrix3d m;
  m << 0, -v(2), v(1), v(2), 0, -v(0), -v(1), v(0), 0;
  return m;
}

// ---- the system terms ----------------------------------------------------------------------

void terms(System &s, int variant, const double *theta, const double *dtheta) {
  const int r = s.r;
  Matrix3d Rb1 = Matrix3d::Identity();
  Vector3d mean_log = Vector3d::Zero(), w_a = Vector3d::Zero();
  for (int i = 0; i < r; ++i) {
    Arm &a = s.arms[i];
    const double *q = theta + s.offset[i], *qd = dtheta + s.offset[i];
    bundle(a, variant, q, qd);
    const Matrix3d Rh = a.Rb * a.T.topLeftCorner<3, 3>();
    const Vector3d l = Rh * a.l_hand;
    a.Rbi = Rh * a.Rg;
    const Matrix3x Jv = a.Rb * a.J.topRows<3>(), Jw = a.Rb * a.J.bottomRows<3>();
    a.Jb.topRows<3>() = Jv - skew(l) * Jw;
    a.Jb.bottomRows<3>() = Jw;
    const Vector3d jdv = a.Rb * a.acc.head<3>(), jdw = a.Rb * a.acc.tail<3>();
    a.w = Jw * Eigen::Map<const VectorXd>(qd, a.n);
    a.b.head<3>() = jdv + jdw.cross(l) + a.w.cross(a.w.cross(l));
    a.b.tail<3>() = jdw;
    // P_i = J_i^-1 D(l)^T, D(l)^T = [[I, [l]x], [0, I]]
    Matrix6d Dt = Matrix6d::Identity();
    Dt.topRightCorner<3, 3>() = skew(l);
    Matrix6d Jh;
    Jh.topRows<3>() = Jv;
    Jh.bottomRows<3>() = Jw;
    a.P = Jh.partialPivLu().solve(Dt);
    a.DP.noalias() = a.D * a.P;
    if (i == 0) Rb1 = a.Rbi;
    mean_log += pinocchio::log3(Matrix3d(a.Rbi * Rb1.transpose()));
    w_a += a.w;
  }
  mean_log /= r;
  w_a /= r;
  const Matrix3d Ra = pinocchio::exp3(mean_log) * Rb1;
  const Matrix3d Ia = Ra * s.inertia * Ra.transpose();
  Matrix6d Ma = Matrix6d::Zero();
  Ma.topLeftCorner<3, 3>() = s.mass * Matrix3d::Identity();
  Ma.bottomRightCorner<3, 3>() = Ia;
  Vector6d Na;
  Na.head<3>() = -s.mass * s.gravity;
  Na.tail<3>() = w_a.cross(Ia * w_a);
  Vector6d bmean = Vector6d::Zero();
  for (int i = 0; i < r; ++i) bmean += s.arms[i].b;
  bmean /= r;
  for (int i = 0; i < r; ++i) {
    Arm &a = s.arms[i];
    const int o = s.offset[i], ni = a.n;
    s.H.block(o, 0, ni, 6).noalias() = a.DP + a.Jb.transpose() * Ma / r;
    for (int j = 0; j < r - 1; ++j) {
      const double c = (i == j ? 1.0 : 0.0) - (i == r - 1 ? 1.0 : 0.0);
      s.H.block(o, 6 * (j + 1), ni, 6) = c * a.DP;
    }
    s.L.segment(o, ni).noalias() = a.E - a.DP * a.b + a.Jb.transpose() * Na / r;
    s.J.block(0, o, 6, ni) = a.Jb / r;
    for (int j = 0; j < r - 1; ++j)
      s.J.block(6 * (j + 1), o, 6, ni) = a.Jb * ((i == j ? 1.0 : 0.0) - 1.0 / r);
  }
  s.Jdqd.head<6>() = bmean;
  for (int j = 0; j < r - 1; ++j) s.Jdqd.segment<6>(6 * (j + 1)) = s.arms[j].b - bmean;
}

}  // namespace

extern "C" {

PIN_EXPORT void *PINAPI(load)(const char *path, char *err, int errlen) {
  try {
    return load_system(path);
  } catch (const std::exception &e) {
    std::snprintf(err, static_cast<size_t>(errlen), "%s", e.what());
    return nullptr;
  }
}

PIN_EXPORT int PINAPI(r)(void *sys) { return static_cast<System *>(sys)->r; }
PIN_EXPORT int PINAPI(n)(void *sys) { return static_cast<System *>(sys)->n; }
PIN_EXPORT const char *PINAPI(name)(void *sys) {
  return static_cast<System *>(sys)->name.c_str();
}

PIN_EXPORT void PINAPI(bundle)(void *sys, int arm, int variant, const double *q,
                               const double *qd, double *T, double *J, double *Jdqd, double *D,
                               double *E) {
  Arm &a = static_cast<System *>(sys)->arms[arm];
  bundle(a, variant, q, qd);
  copy_out(a, T, J, Jdqd, D, E);
}

PIN_EXPORT void PINAPI(bundle_batch)(void *sys, int arm, int variant, const double *qqd, int S,
                                     int k0, int K) {
  System &s = *static_cast<System *>(sys);
  Arm &a = s.arms[arm];
  int st = k0 % S;
  for (int k = 0; k < K; ++k) {
    const double *x = qqd + static_cast<size_t>(st) * 2 * a.n;
    bundle(a, variant, x, x + a.n);
    copy_out(a, s.T, s.Jo, s.Jd, s.D, s.E);
    if (++st == S) st = 0;
  }
}

PIN_EXPORT void PINAPI(bundles_batch)(void *sys, int variant, const double *th,
                                      const double *dth, int S, int k0, int K) {
  System &s = *static_cast<System *>(sys);
  int st = k0 % S;
  for (int k = 0; k < K; ++k) {
    const double *t = th + static_cast<size_t>(st) * s.n, *dt = dth + static_cast<size_t>(st) * s.n;
    for (int i = 0; i < s.r; ++i) {
      Arm &a = s.arms[i];
      bundle(a, variant, t + s.offset[i], dt + s.offset[i]);
      copy_out(a, s.T, s.Jo, s.Jd, s.D, s.E);
    }
    if (++st == S) st = 0;
  }
}

PIN_EXPORT void PINAPI(dynamics)(void *sys, int arm, int kind, const double *q,
                                 const double *qd, const double *qdd, double *D, double *E,
                                 double *tau) {
  Arm &a = static_cast<System *>(sys)->arms[arm];
  dynamics(a, kind, q, qd, qdd);
  if (kind == PIN_DYN_ID) {
    Eigen::Map<VectorXd>(tau, a.n) = a.data->tau;
  } else {
    Eigen::Map<MatrixXd>(D, a.n, a.n) = a.data->M;
    Eigen::Map<VectorXd>(E, a.n) = a.data->nle;
  }
}

PIN_EXPORT void PINAPI(dynamics_batch)(void *sys, int arm, int kind, const double *qqd,
                                       const double *qdd, int S, int k0, int K) {
  System &s = *static_cast<System *>(sys);
  Arm &a = s.arms[arm];
  int st = k0 % S;
  for (int k = 0; k < K; ++k) {
    const double *x = qqd + static_cast<size_t>(st) * 2 * a.n;
    dynamics(a, kind, x, x + a.n, qdd + static_cast<size_t>(st) * a.n);
    if (kind == PIN_DYN_ID) {
      Eigen::Map<VectorXd>(s.E, a.n) = a.data->tau;
    } else {
      Eigen::Map<MatrixXd>(s.D, a.n, a.n) = a.data->M;
      Eigen::Map<VectorXd>(s.E, a.n) = a.data->nle;
    }
    if (++st == S) st = 0;
  }
}

PIN_EXPORT void PINAPI(terms)(void *sys, int variant, const double *theta,
                              const double *dtheta, double *H, double *L, double *J,
                              double *Jdqd) {
  System &s = *static_cast<System *>(sys);
  terms(s, variant, theta, dtheta);
  if (H) Eigen::Map<MatrixXd>(H, s.n, 6 * s.r) = s.H;
  if (L) Eigen::Map<VectorXd>(L, s.n) = s.L;
  if (J) Eigen::Map<MatrixXd>(J, 6 * s.r, s.n) = s.J;
  if (Jdqd) Eigen::Map<VectorXd>(Jdqd, 6 * s.r) = s.Jdqd;
}

PIN_EXPORT void PINAPI(terms_batch)(void *sys, int variant, const double *th,
                                    const double *dth, int S, int k0, int K) {
  System &s = *static_cast<System *>(sys);
  int st = k0 % S;
  for (int k = 0; k < K; ++k) {
    terms(s, variant, th + static_cast<size_t>(st) * s.n, dth + static_cast<size_t>(st) * s.n);
    if (++st == S) st = 0;
  }
}

}  // extern "C"
