// pin_model.hpp: the Pinocchio side's reading of the model files and its two-pass bundle, shared
// by pin_terms.cpp (Pinocchio on double, timed) and pin_codegen.cpp (Pinocchio's templates on
// casadi::SX, emitted as C).
//
// The model files are written by generator/bench/run.py (system_model_text) from the very
// pinocchio.Model objects that generator/reference builds: joint types and placements, link
// inertias, armature, the hand frame and gravity in the arm's base frame, so every contestant
// uses the identical model. The file's format:
//   multiarm-bench-system 1 / name / r / n / gravity / object_mass / object_inertia, then per
//   arm: arm i / base / grasp / gravity_base / joints k / k joint lines / hand ... parent_joint
//   j, then end (matrices column-major).
#ifndef MULTIARM_BENCH_PIN_MODEL_HPP
#define MULTIARM_BENCH_PIN_MODEL_HPP

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "pinocchio/multibody.hpp"
#include "pinocchio/spatial.hpp"
#include "pinocchio/algorithm/crba.hpp"
#include "pinocchio/algorithm/rnea.hpp"
#include "pinocchio/algorithm/frames.hpp"

namespace bench_model {

struct Reader {
  std::istringstream in;
  std::string path;
  explicit Reader(const std::string &p) : path(p) {
    std::ifstream f(p);
    if (!f) throw std::runtime_error("cannot read " + p);
    std::stringstream ss;
    ss << f.rdbuf();
    in.str(ss.str());
  }
  std::string word() {
    std::string w;
    if (!(in >> w)) throw std::runtime_error(path + ": unexpected end of file");
    return w;
  }
  void expect(const std::string &w) {
    std::string got = word();
    if (got != w) throw std::runtime_error(path + ": expected '" + w + "', got '" + got + "'");
  }
  double num() {
    std::string w = word();
    char *end = nullptr;
    double v = std::strtod(w.c_str(), &end);
    if (end == w.c_str() || *end) throw std::runtime_error(path + ": not a number: " + w);
    return v;
  }
  int integer() { return static_cast<int>(num()); }
  template <int R, int C>
  Eigen::Matrix<double, R, C> mat() {  // column-major
    Eigen::Matrix<double, R, C> m;
    for (int j = 0; j < C; ++j)
      for (int i = 0; i < R; ++i) m(i, j) = num();
    return m;
  }
};

inline pinocchio::SE3 se3(const Eigen::Matrix4d &T) {
  return pinocchio::SE3(Eigen::Matrix3d(T.topLeftCorner<3, 3>()),
                        Eigen::Vector3d(T.topRightCorner<3, 1>()));
}

inline pinocchio::JointModel joint_model(const std::string &type, const Eigen::Vector3d &axis) {
  using namespace pinocchio;
  if (type == "RX") return JointModelRX();
  if (type == "RY") return JointModelRY();
  if (type == "RZ") return JointModelRZ();
  if (type == "PX") return JointModelPX();
  if (type == "PY") return JointModelPY();
  if (type == "PZ") return JointModelPZ();
  if (type == "RU") return JointModelRevoluteUnaligned(axis);
  if (type == "PU") return JointModelPrismaticUnaligned(axis);
  throw std::runtime_error("unknown joint type " + type);
}

// One arm of a model file: its Pinocchio model (gravity in its base frame), hand frame, mount.
struct ArmModel {
  pinocchio::Model model;
  pinocchio::FrameIndex hand = 0;
  Eigen::Matrix4d base, grasp;
};

inline void read_arm(Reader &rd, ArmModel &a) {
  using namespace pinocchio;
  rd.expect("base");
  a.base = rd.mat<4, 4>();
  rd.expect("grasp");
  a.grasp = rd.mat<4, 4>();
  rd.expect("gravity_base");
  Eigen::Vector3d g = rd.mat<3, 1>();
  rd.expect("joints");
  int nj = rd.integer();
  JointIndex parent = 0;
  std::vector<double> armature;
  for (int k = 0; k < nj; ++k) {
    rd.expect("joint");
    std::string type = rd.word();
    rd.expect("axis");
    Eigen::Vector3d axis = rd.mat<3, 1>();
    rd.expect("placement");
    Eigen::Matrix4d pl = rd.mat<4, 4>();
    rd.expect("mass");
    double m = rd.num();
    rd.expect("lever");
    Eigen::Vector3d c = rd.mat<3, 1>();
    rd.expect("inertia");
    Eigen::Matrix3d I = rd.mat<3, 3>();
    rd.expect("armature");
    armature.push_back(rd.num());
    parent =
        a.model.addJoint(parent, joint_model(type, axis), se3(pl), "joint" + std::to_string(k));
    a.model.appendBodyToJoint(parent, Inertia(m, c, I), SE3::Identity());
  }
  for (int k = 0; k < nj; ++k) a.model.armature[k] = armature[k];
  rd.expect("hand");
  Eigen::Matrix4d hand = rd.mat<4, 4>();
  rd.expect("parent_joint");
  int pj = rd.integer();
  a.hand = a.model.addFrame(Frame("hand", static_cast<JointIndex>(pj), se3(hand), OP_FRAME));
  a.model.gravity.linear(g);
}

struct SystemModel {
  std::string name;
  int r = 0, n = 0;
  Eigen::Vector3d gravity;
  double mass = 0;
  Eigen::Matrix3d inertia;
  std::vector<ArmModel> arms;
};

inline SystemModel read_system(const std::string &path) {
  Reader rd(path);
  SystemModel s;
  rd.expect("multiarm-bench-system");
  rd.expect("1");
  rd.expect("name");
  s.name = rd.word();
  rd.expect("r");
  s.r = rd.integer();
  rd.expect("n");
  s.n = rd.integer();
  rd.expect("gravity");
  s.gravity = rd.mat<3, 1>();
  rd.expect("object_mass");
  s.mass = rd.num();
  rd.expect("object_inertia");
  s.inertia = rd.mat<3, 3>();
  s.arms.resize(s.r);
  int joints = 0;
  for (int i = 0; i < s.r; ++i) {
    rd.expect("arm");
    if (rd.integer() != i) throw std::runtime_error(path + ": arms out of order");
    read_arm(rd, s.arms[i]);
    joints += s.arms[i].model.nv;
  }
  rd.expect("end");
  if (joints != s.n) throw std::runtime_error(path + ": joint count mismatch");
  return s;
}

// Copies the strict upper triangle of M to the lower one (crba fills only the upper).
template <typename Matrix>
void symmetrise(Matrix &M) {
  for (Eigen::Index j = 0; j < M.cols(); ++j)
    for (Eigen::Index i = j + 1; i < M.rows(); ++i) M(i, j) = M(j, i);
}

// Pinocchio's fastest call sequence for the per-arm bundle: two passes over the arm.
//   1. crba in the WORLD convention: beside M it leaves the joint placements data.oMi and the
//      world joint Jacobians data.J, so the hand's placement (updateFramePlacement) and
//      Jacobian (getFrameJacobian, LOCAL_WORLD_ALIGNED) cost no further pass;
//   2. nonLinearEffects: nle, and on the way every joint's velocity data.v and acceleration
//      data.a_gf at zero joint acceleration, with gravity as the base acceleration -g. The
//      hand's classical acceleration (J̇θ̇) is read from those, and g is added back to its
//      linear part (a base acceleration reaches every point unchanged in world axes).
// Outputs as the generated bundle writes them: T (4 x 4), J (6 x n), J̇θ̇ (6), D symmetric, E.
template <typename Scalar, typename Config, typename Tangent, typename Mat4, typename Mat6x,
          typename Vec6>
void two_pass_bundle(const pinocchio::ModelTpl<Scalar> &model, pinocchio::DataTpl<Scalar> &data,
                     pinocchio::FrameIndex hand, const Config &q, const Tangent &v, Mat4 &T,
                     Mat6x &J, Vec6 &acc) {
  using namespace pinocchio;
  typedef MotionTpl<Scalar> Motion;
  crba(model, data, q, Convention::WORLD);
  symmetrise(data.M);
  updateFramePlacement(model, data, hand);
  getFrameJacobian(model, data, hand, LOCAL_WORLD_ALIGNED, J);
  nonLinearEffects(model, data, q, v);
  const FrameTpl<Scalar> &f = model.frames[hand];
  const Motion vf = f.placement.actInv(data.v[f.parentJoint]);
  const Motion af = f.placement.actInv(data.a_gf[f.parentJoint]);
  const typename SE3Tpl<Scalar>::Matrix3 &R = data.oMf[hand].rotation();
  acc.template head<3>() =
      R * (af.linear() + vf.angular().cross(vf.linear())) + model.gravity.linear();
  acc.template tail<3>() = R * af.angular();
  T = data.oMf[hand].toHomogeneousMatrix();
}

}  // namespace bench_model

#endif  // MULTIARM_BENCH_PIN_MODEL_HPP
