// pin_codegen.cpp: Pinocchio's own code generation, a contestant of `multiarm bench` (issue 15).
//
//   pin_codegen MODEL_FILE ARM NAME OUT_DIR
//
// Instantiates Pinocchio's algorithms on casadi::SX for arm ARM of a model file (pin_model.hpp)
// and builds, as CasADi Functions with common-subexpression elimination (the "cse" option):
//   NAME_bundle(q, qd) -> T, J, Jdot_qdot, D, E   the per-arm bundle, by the two-pass sequence
//                                                 of pin_model.hpp (the fastest on double)
//   NAME_DE(q, qd)     -> D, E                    crba + nonLinearEffects in one Function
//   NAME_D(q) -> D, NAME_E(q, qd) -> E            the same as two Functions
//   NAME_ID(q, qd, qdd) -> tau                    rnea: inverse dynamics at a given acceleration
// D is symmetrised (crba fills the upper triangle). Writes OUT_DIR/NAME.c and NAME.h (CasADi's
// CodeGenerator, double, internal symbols prefixed NAME_cs) and each Function serialised as
// OUT_DIR/NAME_<f>.casadi (Function::save), which generator/bench loads to compose the control
// step from these kernels.
//
// Compiling this file instantiates Pinocchio's templates on casadi::SX (a few minutes), so
// benchmarks/Makefile builds it once into the build cache; running it takes about a second.
#include <pinocchio/autodiff/casadi.hpp>

#include <cstdio>
#include <string>
#include <vector>

#include "pin_model.hpp"

namespace {

typedef casadi::SX SX;
typedef pinocchio::ModelTpl<SX> ModelSX;
typedef pinocchio::DataTpl<SX> DataSX;
typedef Eigen::Matrix<SX, Eigen::Dynamic, 1> VectorSX;
typedef Eigen::Matrix<SX, Eigen::Dynamic, Eigen::Dynamic> MatrixSX;

template <typename Eig>
SX to_sx(const Eig &m) {
  SX out(m.rows(), m.cols());
  pinocchio::casadi::copy(m, out);
  return out;
}

VectorSX to_eigen(const SX &s) {
  VectorSX v(s.size1());
  pinocchio::casadi::copy(s, v);
  return v;
}

const casadi::Dict CSE = {{"cse", true}};

}  // namespace

int main(int argc, char **argv) {
  if (argc != 5) {
    std::fprintf(stderr, "usage: pin_codegen MODEL_FILE ARM NAME OUT_DIR\n");
    return 2;
  }
  try {
    const bench_model::SystemModel sys = bench_model::read_system(argv[1]);
    const int arm = std::atoi(argv[2]);
    if (arm < 0 || arm >= sys.r) throw std::runtime_error("no such arm");
    const std::string name = argv[3], out = std::string(argv[4]) + "/";
    const bench_model::ArmModel &a = sys.arms[arm];
    const ModelSX model = a.model.cast<SX>();
    const int n = model.nv;
    const SX q = SX::sym("q", n), qd = SX::sym("qd", n), qdd = SX::sym("qdd", n);
    const VectorSX qe = to_eigen(q), qde = to_eigen(qd), qdde = to_eigen(qdd);
    std::vector<casadi::Function> fs;
    {
      DataSX data(model);
      Eigen::Matrix<SX, 4, 4> T;
      Eigen::Matrix<SX, 6, Eigen::Dynamic> J = Eigen::Matrix<SX, 6, Eigen::Dynamic>::Zero(6, n);
      Eigen::Matrix<SX, 6, 1> acc;
      bench_model::two_pass_bundle(model, data, a.hand, qe, qde, T, J, acc);
      fs.emplace_back(name + "_bundle", std::vector<SX>{q, qd},
                      std::vector<SX>{to_sx(T), to_sx(J), to_sx(acc), to_sx(data.M),
                                      to_sx(data.nle)},
                      std::vector<std::string>{"q", "qd"},
                      std::vector<std::string>{"T", "J", "Jdot_qdot", "D", "E"}, CSE);
    }
    {
      DataSX data(model);
      pinocchio::crba(model, data, qe);
      bench_model::symmetrise(data.M);
      pinocchio::nonLinearEffects(model, data, qe, qde);
      fs.emplace_back(name + "_DE", std::vector<SX>{q, qd},
                      std::vector<SX>{to_sx(data.M), to_sx(data.nle)},
                      std::vector<std::string>{"q", "qd"}, std::vector<std::string>{"D", "E"},
                      CSE);
    }
    {
      DataSX data(model);
      pinocchio::crba(model, data, qe);
      bench_model::symmetrise(data.M);
      fs.emplace_back(name + "_D", std::vector<SX>{q}, std::vector<SX>{to_sx(data.M)},
                      std::vector<std::string>{"q"}, std::vector<std::string>{"D"}, CSE);
      pinocchio::nonLinearEffects(model, data, qe, qde);
      fs.emplace_back(name + "_E", std::vector<SX>{q, qd}, std::vector<SX>{to_sx(data.nle)},
                      std::vector<std::string>{"q", "qd"}, std::vector<std::string>{"E"}, CSE);
    }
    {
      DataSX data(model);
      pinocchio::rnea(model, data, qe, qde, qdde);
      fs.emplace_back(name + "_ID", std::vector<SX>{q, qd, qdd}, std::vector<SX>{to_sx(data.tau)},
                      std::vector<std::string>{"q", "qd", "qdd"},
                      std::vector<std::string>{"tau"}, CSE);
    }
    casadi::CodeGenerator cg(name + ".c", casadi::Dict{{"with_header", true},
                                                       {"casadi_real", "double"},
                                                       {"casadi_int", "int"},
                                                       {"prefix", name + "_cs"}});
    for (const casadi::Function &f : fs) {
      cg.add(f);
      f.save(out + f.name() + ".casadi");
    }
    cg.generate(out);
  } catch (const std::exception &e) {
    std::fprintf(stderr, "pin_codegen: %s\n", e.what());
    return 1;
  }
  return 0;
}
