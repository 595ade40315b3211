// harness.cpp: interleaved timing of the generated C against Pinocchio C++ (issue 7).
//
//   bench_harness --data DIR --bundle SYS --terms SYS --step SYS,SYS,... [--structure SYS,...]
//                 [--reps R] [--target-us T] [--min-batch K | --batch K] [--cpu C]
//                 [--groups bundle,terms,step,structure]
//   bench_harness ... --callgrind VARIANT --calls N     (one variant, for valgrind)
//   bench_harness ... --list                            (the variant names)
//
// Timing: every variant of a group runs K calls (a batch calibrated to about T microseconds,
// and at least --min-batch calls; or exactly --batch calls) over the same states, cycling
// through them; one repetition runs every variant of the group
// once in a freshly shuffled order, so A and B alternate throughout the run and drift or
// frequency changes hit all variants alike. Reported: the median over R repetitions of the
// per-call time of a batch (plus quartiles and the minimum). Everything is printed as JSON.
//
// Callgrind: bench_measured() (never inlined) runs N calls of one variant after a warm-up
// call, so valgrind --tool=callgrind --toggle-collect=bench_measured counts exactly those.
#include <sched.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <functional>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "bench.h"

// ---- registry of generated systems (filled by constructors in bench_system.c objects) ------

static const bench_system *g_systems[64];
static int g_nsystems;

extern "C" void bench_register(const bench_system *s) {
  if (g_nsystems < 64) g_systems[g_nsystems++] = s;
}

static const bench_system *find_system(const std::string &name) {
  for (int i = 0; i < g_nsystems; ++i)
    if (name == g_systems[i]->name) return g_systems[i];
  return nullptr;
}

// ---- Pinocchio builds that are linked in ---------------------------------------------------

struct PinApi {
  const char *tag;
  void *(*load)(const char *, char *, int);
  void (*bundle)(void *, int, int, const double *, const double *, double *, double *, double *,
                 double *, double *);
  void (*bundle_batch)(void *, int, int, const double *, int, int, int);
  void (*bundles_batch)(void *, int, const double *, const double *, int, int, int);
  void (*terms)(void *, int, const double *, const double *, double *, double *, double *,
                double *);
  void (*terms_batch)(void *, int, const double *, const double *, int, int, int);
};

#define PIN_API(P) \
  { #P, P##_load, P##_bundle, P##_bundle_batch, P##_bundles_batch, P##_terms, P##_terms_batch }

static std::vector<PinApi> pin_apis() {
  std::vector<PinApi> v;
#ifdef BENCH_WITH_PINLIB
  v.push_back(PinApi PIN_API(pinlib));
#endif
#ifdef BENCH_WITH_PINHDR
  v.push_back(PinApi PIN_API(pinhdr));
#endif
  return v;
}

static const char *VARIANT_TAG[2] = {"sep", "all"};

// ---- data files ----------------------------------------------------------------------------

struct States {
  int S = 0, n = 0, r = 0;
  std::vector<double> theta, dtheta, f_h;  // packed, S x n, S x n, S x 6r
};

static std::vector<double> read_numbers(const std::string &path, std::vector<std::string> &head,
                                        int nhead) {
  std::ifstream f(path);
  if (!f) throw std::runtime_error("cannot read " + path);
  for (int i = 0; i < nhead; ++i) {
    std::string w;
    f >> w;
    head.push_back(w);
  }
  std::vector<double> x;
  double v;
  while (f >> v) x.push_back(v);
  return x;
}

static States read_states(const std::string &path) {
  std::vector<std::string> h;
  std::vector<double> x = read_numbers(path, h, 4);
  if (h[0] != "multiarm-bench-states") throw std::runtime_error(path + ": bad header");
  States s;
  s.S = std::atoi(h[1].c_str());
  s.n = std::atoi(h[2].c_str());
  s.r = std::atoi(h[3].c_str());
  const size_t row = 2 * s.n + 6 * s.r;
  if (x.size() != row * s.S) throw std::runtime_error(path + ": wrong number of values");
  for (int k = 0; k < s.S; ++k) {
    const double *p = &x[row * k];
    s.theta.insert(s.theta.end(), p, p + s.n);
    s.dtheta.insert(s.dtheta.end(), p + s.n, p + 2 * s.n);
    s.f_h.insert(s.f_h.end(), p + 2 * s.n, p + row);
  }
  return s;
}

struct ArmStates {
  int S = 0, n = 0;
  std::vector<double> qqd;  // S x [q qd]
};

static ArmStates read_arm_states(const std::string &path) {
  std::vector<std::string> h;
  ArmStates a;
  a.qqd = read_numbers(path, h, 3);
  if (h[0] != "multiarm-bench-arm-states") throw std::runtime_error(path + ": bad header");
  a.S = std::atoi(h[1].c_str());
  a.n = std::atoi(h[2].c_str());
  if (a.qqd.size() != static_cast<size_t>(2 * a.n * a.S))
    throw std::runtime_error(path + ": wrong number of values");
  return a;
}

// ---- variants and the interleaved loop -----------------------------------------------------

struct Variant {
  std::string group, name, what;
  std::function<void(int, int)> run;  // (first state, calls)
  int K = 1;
  std::vector<double> ns;  // per-call time of each repetition
};

static double now_ns() {
  return std::chrono::duration<double, std::nano>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

static int g_min_batch = 1, g_fixed_batch = 0;

static void calibrate(Variant &v, double target_ns) {
  for (int i = 0; i < 3; ++i) v.run(0, 1);
  if (g_fixed_batch > 0) {
    v.K = g_fixed_batch;
    return;
  }
  int k = 1;
  double t = 0;
  for (;;) {
    double t0 = now_ns();
    v.run(0, k);
    t = now_ns() - t0;
    if (t > target_ns / 4 || k > (1 << 20)) break;
    k *= 2;
  }
  double per = t / k;
  v.K = std::max(g_min_batch, static_cast<int>(target_ns / per));
}

static void run_group(std::vector<Variant *> &vs, int reps, double target_ns) {
  for (Variant *v : vs) calibrate(*v, target_ns);
  unsigned long long seed = 0x9E3779B97F4A7C15ull;
  std::vector<size_t> order(vs.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  for (int rep = 0; rep < reps; ++rep) {
    for (size_t i = order.size(); i > 1; --i) {  // Fisher-Yates with a fixed LCG
      seed = seed * 6364136223846793005ull + 1442695040888963407ull;
      std::swap(order[i - 1], order[(seed >> 33) % i]);
    }
    for (size_t idx : order) {
      Variant &v = *vs[idx];
      const int k0 = rep * v.K;
      double t0 = now_ns();
      v.run(k0, v.K);
      double t1 = now_ns();
      v.ns.push_back((t1 - t0) / v.K);
    }
  }
}

static double quantile(std::vector<double> x, double q) {
  if (x.empty()) return NAN;
  std::sort(x.begin(), x.end());
  double pos = q * (x.size() - 1);
  size_t i = static_cast<size_t>(pos);
  double f = pos - i;
  return i + 1 < x.size() ? x[i] * (1 - f) + x[i + 1] * f : x[i];
}

extern "C" __attribute__((noinline)) void bench_measured(Variant *v, int calls) {
  v->run(0, calls);
}

// ---- JSON ----------------------------------------------------------------------------------

struct Json {
  std::ostringstream o;
  bool first = true;
  void key(const std::string &k) {
    if (!first) o << ",";
    first = false;
    o << "\"" << k << "\":";
  }
  void open(const std::string &k) {
    key(k);
    o << "{";
    first = true;
  }
  void close() {
    o << "}";
    first = false;
  }
  void num(const std::string &k, double v) {
    key(k);
    if (std::isfinite(v)) {
      char b[64];
      std::snprintf(b, sizeof b, "%.6g", v);
      o << b;
    } else {
      o << "null";
    }
  }
  void str(const std::string &k, const std::string &v) {
    key(k);
    o << "\"" << v << "\"";
  }
};

// ---- cross-checks --------------------------------------------------------------------------

struct Diff {
  double abs = 0, scale = 0;
  void add(const double *a, const double *b, size_t n) {
    for (size_t i = 0; i < n; ++i) {
      abs = std::max(abs, std::fabs(a[i] - b[i]));
      scale = std::max(scale, std::fabs(a[i]));
    }
  }
  double rel() const { return scale > 0 ? abs / scale : abs; }
};

// ---- main ----------------------------------------------------------------------------------

static std::vector<std::string> split(const std::string &s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string w;
  while (std::getline(ss, w, ','))
    if (!w.empty()) out.push_back(w);
  return out;
}

struct SysRun {
  const bench_system *gen = nullptr;
  void *ctx = nullptr;
  States st;
  std::vector<std::pair<const PinApi *, void *>> pin;
};

int main(int argc, char **argv) {
  std::string data = ".", bundle_sys, terms_sys, callgrind;
  std::vector<std::string> step_sys, structure_sys;
  std::vector<std::string> groups = {"bundle", "terms", "step", "structure"};
  int reps = 1000, calls = 1000, cpu = -1;
  double target_us = 200;
  bool list = false;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    auto val = [&]() -> std::string {
      if (i + 1 >= argc) throw std::runtime_error("missing value after " + a);
      return argv[++i];
    };
    if (a == "--data") data = val();
    else if (a == "--bundle") bundle_sys = val();
    else if (a == "--terms") terms_sys = val();
    else if (a == "--step") step_sys = split(val());
    else if (a == "--structure") structure_sys = split(val());
    else if (a == "--groups") groups = split(val());
    else if (a == "--reps") reps = std::atoi(val().c_str());
    else if (a == "--target-us") target_us = std::atof(val().c_str());
    else if (a == "--cpu") cpu = std::atoi(val().c_str());
    else if (a == "--callgrind") callgrind = val();
    else if (a == "--calls") calls = std::atoi(val().c_str());
    else if (a == "--min-batch") g_min_batch = std::max(1, std::atoi(val().c_str()));
    else if (a == "--batch") g_fixed_batch = std::atoi(val().c_str());
    else if (a == "--list") list = true;
    else {
      std::fprintf(stderr, "bench_harness: unknown argument %s\n", a.c_str());
      return 2;
    }
  }
  if (cpu >= 0) {
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(cpu, &set);
    if (sched_setaffinity(0, sizeof set, &set) != 0) std::fprintf(stderr, "affinity failed\n");
  }
  const std::vector<PinApi> apis = pin_apis();
  char err[512] = {0};
  std::map<std::string, SysRun> sys;
  auto need = [&](const std::string &name) -> SysRun & {
    auto it = sys.find(name);
    if (it != sys.end()) return it->second;
    SysRun &s = sys[name];
    s.gen = find_system(name);
    if (!s.gen) throw std::runtime_error("system not linked into the harness: " + name);
    s.st = read_states(data + "/" + name + ".states");
    if (s.st.n != s.gen->n || s.st.r != s.gen->r)
      throw std::runtime_error(name + ": states do not match the generated system");
    s.ctx = s.gen->create(s.st.S, s.st.theta.data(), s.st.dtheta.data(), s.st.f_h.data(), err,
                          sizeof err);
    if (!s.ctx) throw std::runtime_error(name + ": " + err);
    for (const PinApi &api : apis) {
      void *p = api.load((data + "/" + name + ".sys").c_str(), err, sizeof err);
      if (!p) throw std::runtime_error(std::string(api.tag) + ": " + err);
      s.pin.emplace_back(&api, p);
    }
    return s;
  };

  std::vector<Variant> all;
  all.reserve(256);
  Json js;
  js.o << "{";
  js.open("meta");
  js.num("reps", reps);
  js.num("target_us", target_us);
  js.num("min_batch", g_min_batch);
  js.num("fixed_batch", g_fixed_batch);
  js.str("pinocchio_builds", [&] {
    std::string t;
    for (auto &a : apis) t += std::string(t.empty() ? "" : ",") + a.tag;
    return t;
  }());
  js.close();
  js.open("checks");

  ArmStates arm;
  bool want_bundle = std::find(groups.begin(), groups.end(), "bundle") != groups.end();
  bool want_terms = std::find(groups.begin(), groups.end(), "terms") != groups.end();
  bool want_step = std::find(groups.begin(), groups.end(), "step") != groups.end();
  bool want_structure = std::find(groups.begin(), groups.end(), "structure") != groups.end();
  static double o_T[16], o_J[6 * 64], o_Jd[6], o_D[64 * 64], o_E[64];

  try {
    // ---- group "bundle": the per-arm bundle of arm 0 of one system
    if (want_bundle && !bundle_sys.empty()) {
      SysRun &s = need(bundle_sys);
      arm = read_arm_states(data + "/arm_states.txt");
      const int n0 = arm.n;
      const bench_system *g = s.gen;
      void *ctx = s.ctx;
      ArmStates *A = &arm;
      Variant v;
      v.group = "bundle";
      v.name = "gen";
      v.what = std::string(g->name) + "_arm0_bundle (generated C)";
      v.run = [g, ctx, A](int k0, int K) {
        int st = k0 % A->S;
        for (int k = 0; k < K; ++k) {
          const double *x = &A->qqd[static_cast<size_t>(st) * 2 * A->n];
          g->arm0_bundle(ctx, x, x + A->n, o_T, o_J, o_Jd, o_D, o_E);
          if (++st == A->S) st = 0;
        }
      };
      all.push_back(v);
      for (auto &pp : s.pin) {
        for (int var = 0; var < 2; ++var) {
          const PinApi *api = pp.first;
          void *p = pp.second;
          Variant w;
          w.group = "bundle";
          w.name = std::string(api->tag) + "_" + VARIANT_TAG[var];
          w.what = var == PIN_SEPARATE ? "crba + nonLinearEffects + forwardKinematics + "
                                         "updateFramePlacement + computeFrameJacobian + "
                                         "getFrameClassicalAcceleration"
                                       : "computeAllTerms + updateFramePlacement + "
                                         "getFrameJacobian + getFrameClassicalAcceleration";
          w.run = [api, p, var, A](int k0, int K) {
            api->bundle_batch(p, 0, var, A->qqd.data(), A->S, k0, K);
          };
          all.push_back(w);
          // cross-check against the generated bundle at every state
          Diff dT, dJ, dA, dD, dE;
          static double T[16], J[6 * 64], Jd[6], D[64 * 64], E[64];
          for (int k = 0; k < arm.S; ++k) {
            const double *x = &arm.qqd[static_cast<size_t>(k) * 2 * n0];
            g->arm0_bundle(ctx, x, x + n0, o_T, o_J, o_Jd, o_D, o_E);
            api->bundle(p, 0, var, x, x + n0, T, J, Jd, D, E);
            dT.add(o_T, T, 16);
            dJ.add(o_J, J, 6 * n0);
            dA.add(o_Jd, Jd, 6);
            dD.add(o_D, D, n0 * n0);
            dE.add(o_E, E, n0);
          }
          js.open("bundle_" + w.name);
          js.num("states", arm.S);
          js.num("T", dT.rel());
          js.num("J", dJ.rel());
          js.num("Jdqd", dA.rel());
          js.num("D", dD.rel());
          js.num("E", dE.rel());
          js.close();
        }
      }
    }
    // ---- group "terms": H, L, J, Jdot qd of one system
    if (want_terms && !terms_sys.empty()) {
      SysRun &s = need(terms_sys);
      const bench_system *g = s.gen;
      void *ctx = s.ctx;
      const char *names[] = {"gen_H", "gen_L", "gen_J", "gen_Jdqd", "gen_all4", "gen_control",
                             "gen_arm_terms"};
      const char *what[] = {"_H", "_L", "_J", "_Jdot_qdot", "_H + _L + _J + _Jdot_qdot",
                            "_measure (step terms) + _control (tau_p = H x_p, tau_f, "
                            "tau_m = L as products)",
                            "_arm_terms (all per-arm terms, world frame)"};
      for (int w = 0; w <= BENCH_TERM_ARM_TERMS; ++w) {
        Variant v;
        v.group = "terms";
        v.name = names[w];
        v.what = std::string(g->name) + what[w];
        v.run = [g, ctx, w](int k0, int K) { g->terms_batch(ctx, w, k0, K); };
        all.push_back(v);
      }
      const int n = g->n, nu = g->nu;
      std::vector<double> H(n * nu), L(n), J(nu * n), Jd(nu), H2(n * nu), L2(n), J2(nu * n),
          Jd2(nu);
      States *st = &s.st;
      for (auto &pp : s.pin) {
        for (int var = 0; var < 2; ++var) {
          const PinApi *api = pp.first;
          void *p = pp.second;
          Variant v;
          v.group = "terms";
          v.name = std::string(api->tag) + "_" + VARIANT_TAG[var] + "_all4";
          v.what = "r Pinocchio bundles + Eigen composition of H, L, J, Jdot qd";
          v.run = [api, p, var, st](int k0, int K) {
            api->terms_batch(p, var, st->theta.data(), st->dtheta.data(), st->S, k0, K);
          };
          all.push_back(v);
          Variant b;
          b.group = "terms";
          b.name = std::string(api->tag) + "_" + VARIANT_TAG[var] + "_bundles";
          b.what = "the r Pinocchio bundles alone";
          b.run = [api, p, var, st](int k0, int K) {
            api->bundles_batch(p, var, st->theta.data(), st->dtheta.data(), st->S, k0, K);
          };
          all.push_back(b);
          Diff dH, dL, dJ, dA;
          for (int k = 0; k < st->S; ++k) {
            g->terms_at(ctx, k, H.data(), L.data(), J.data(), Jd.data());
            api->terms(p, var, &st->theta[static_cast<size_t>(k) * n],
                       &st->dtheta[static_cast<size_t>(k) * n], H2.data(), L2.data(), J2.data(),
                       Jd2.data());
            dH.add(H.data(), H2.data(), H.size());
            dL.add(L.data(), L2.data(), L.size());
            dJ.add(J.data(), J2.data(), J.size());
            dA.add(Jd.data(), Jd2.data(), Jd.size());
          }
          js.open("terms_" + v.name);
          js.num("states", st->S);
          js.num("H", dH.rel());
          js.num("L", dL.rel());
          js.num("J", dJ.rel());
          js.num("Jdqd", dA.rel());
          js.close();
        }
      }
    }
    // ---- group "step": the runtime's control step for each system, and r Pinocchio bundles
    if (want_step) {
      for (const std::string &name : step_sys) {
        SysRun &s = need(name);
        const bench_system *g = s.gen;
        void *ctx = s.ctx;
        Variant v;
        v.group = "step";
        v.name = "gen_step_" + name;
        v.what = std::string(g->name) + "_ctrl_step (r = " + std::to_string(g->r) + ")";
        v.run = [g, ctx](int k0, int K) { g->step_batch(ctx, k0, K); };
        all.push_back(v);
        States *st = &s.st;
        for (auto &pp : s.pin) {
          for (int var = 0; var < 2; ++var) {
            const PinApi *api = pp.first;
            void *p = pp.second;
            Variant b;
            b.group = "step";
            b.name = std::string(api->tag) + "_" + VARIANT_TAG[var] + "_bundles_" + name;
            b.what = "the r per-arm Pinocchio bundles (r = " + std::to_string(g->r) + ")";
            b.run = [api, p, var, st](int k0, int K) {
              api->bundles_batch(p, var, st->theta.data(), st->dtheta.data(), st->S, k0, K);
            };
            all.push_back(b);
          }
        }
      }
    }
    // ---- group "structure": measure + control as generated, expanded, and fused
    if (want_structure) {
      for (const std::string &name : structure_sys) {
        SysRun &s = need(name);
        const bench_system *g = s.gen;
        void *ctx = s.ctx;
        if (!g->has_expanded) throw std::runtime_error(name + ": no expanded kernels linked");
        const int kinds[] = {BENCH_TERM_MEASURE_CONTROL, BENCH_TERM_X_SEPARATE, BENCH_TERM_X_FUSED};
        const char *tags[] = {"gen_measure_control_", "x_separate_", "x_fused_"};
        const char *what[] = {"_measure + _control as generated (MX: per-arm kernels called)",
                              "measure and control each expanded to one SX function (CSE)",
                              "measure and control in one expanded SX function (CSE)"};
        for (int w = 0; w < 3; ++w) {
          Variant v;
          v.group = "structure";
          v.name = std::string(tags[w]) + name;
          v.what = what[w];
          const int kind = kinds[w];
          v.run = [g, ctx, kind](int k0, int K) { g->terms_batch(ctx, kind, k0, K); };
          all.push_back(v);
        }
        js.open("structure_" + name);
        js.num("states", s.st.S);
        js.num("max_rel_diff", g->expanded_check(ctx));
        js.close();
      }
    }
  } catch (const std::exception &e) {
    std::fprintf(stderr, "bench_harness: %s\n", e.what());
    return 1;
  }
  js.close();  // checks

  if (list) {
    for (auto &v : all)
      std::printf("%s\t%s\t%s\n", v.group.c_str(), v.name.c_str(), v.what.c_str());
    return 0;
  }
  if (!callgrind.empty()) {
    for (auto &v : all) {
      if (v.name == callgrind) {
        v.run(0, 2);  // warm-up: lazy binding, first-touch of the states
        bench_measured(&v, calls);
        std::printf("{\"variant\":\"%s\",\"calls\":%d}\n", v.name.c_str(), calls);
        return 0;
      }
    }
    std::fprintf(stderr, "bench_harness: no variant %s\n", callgrind.c_str());
    return 1;
  }

  const double t_start = now_ns();
  for (const std::string &grp : groups) {
    std::vector<Variant *> vs;
    for (auto &v : all)
      if (v.group == grp) vs.push_back(&v);
    if (!vs.empty()) run_group(vs, reps, target_us * 1e3);
  }
  js.open("variants");
  for (auto &v : all) {
    if (v.ns.empty()) continue;
    js.open(v.name);
    js.str("group", v.group);
    js.str("what", v.what);
    js.num("batch", v.K);
    js.num("reps", static_cast<double>(v.ns.size()));
    js.num("median_ns", quantile(v.ns, 0.5));
    js.num("p25_ns", quantile(v.ns, 0.25));
    js.num("p75_ns", quantile(v.ns, 0.75));
    js.num("min_ns", quantile(v.ns, 0.0));
    js.close();
  }
  js.close();
  js.open("step_stats");
  for (auto &kv : sys) {
    long steps, faults, damped, sat;
    kv.second.gen->step_stats(kv.second.ctx, &steps, &faults, &damped, &sat);
    if (!steps) continue;
    js.open(kv.first);
    js.num("steps", static_cast<double>(steps));
    js.num("faults", static_cast<double>(faults));
    js.num("damped", static_cast<double>(damped));
    js.num("saturated", static_cast<double>(sat));
    js.close();
  }
  js.close();
  js.num("seconds", (now_ns() - t_start) * 1e-9);
  js.o << "}";
  std::printf("%s\n", js.o.str().c_str());
  return 0;
}
