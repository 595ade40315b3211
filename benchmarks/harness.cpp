// harness.cpp: interleaved timing of the generated C against Pinocchio C++ (issue 7).
//
//   bench_harness --data DIR --bundle SYS --terms SYS --step SYS,SYS,... [--structure SYS,...]
//                 [--kernels SET,... (default: every set linked in)] [--reps R]
//                 [--target-us T] [--min-batch K | --batch K] [--cpu C] [--evict-mb M]
//                 [--groups bundle,dynamics,terms,step,step_cold,structure]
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
// Cold (group step_cold): every step variant again, one call per repetition after evicting
// the caches as a controller's 7 ms period of other work would (a write to every 64-byte line
// of an M MB buffer, default 16, and 128 kB of straight-line code for the instruction cache);
// only the call is timed. A step system named P has a twin P_pcg when the step composed from
// Pinocchio-codegen kernels is linked in (generator/bench/composed_step.py): its variants are
// pcg_step_P, checked against gen_step_P torque for torque at every state; likewise a twin
// P_pin, the step whose per-arm part is Pinocchio's C++ API (pin_step.cpp, bench_pin_step.c):
// pin_step_P.
//
// Callgrind: bench_measured() (never inlined) runs N calls of one variant after a warm-up
// call, so valgrind --tool=callgrind --toggle-collect=bench_measured counts exactly those (for
// a cold variant: N times eviction, then one call).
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

// ---- registries, filled by constructors in the C objects before main --------------------------

// Zero-initialised members: constant initialisation, so a constructor that runs before this
// file's dynamic initialisation still finds it empty and ready.
template <typename T, int N>
struct Registry {
  const T *items[N] = {};
  int n = 0;
  void add(const T *t) {
    if (n < N) items[n++] = t;
  }
  const T *find(const std::string &name) const {
    for (int i = 0; i < n; ++i)
      if (name == items[i]->name) return items[i];
    return nullptr;
  }
};

static Registry<bench_system, 64> g_systems;      // generated systems (bench_system.c)
static Registry<bench_kernels, 16> g_kernels;     // per-arm kernel sets (bench_kernels.c)
static Registry<bench_pin_step, 16> g_pin_steps;  // steps on Pinocchio's C++ API (bench_pin_step.c)

extern "C" void bench_register(const bench_system *s) { g_systems.add(s); }
extern "C" void bench_register_kernels(const bench_kernels *k) { g_kernels.add(k); }
extern "C" void bench_register_pin_step(const bench_pin_step *s) { g_pin_steps.add(s); }

static const bench_system *find_system(const std::string &name) { return g_systems.find(name); }
static const bench_kernels *find_kernels(const std::string &name) { return g_kernels.find(name); }
static const bench_pin_step *find_pin_step(const std::string &name) {
  return g_pin_steps.find(name);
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
  void (*dynamics)(void *, int, int, const double *, const double *, const double *, double *,
                   double *, double *);
  void (*dynamics_batch)(void *, int, int, const double *, const double *, int, int, int);
};

#define PIN_API(P)                                                                           \
  {                                                                                          \
    #P, P##_load, P##_bundle, P##_bundle_batch, P##_bundles_batch, P##_terms, P##_terms_batch, \
        P##_dynamics, P##_dynamics_batch                                                     \
  }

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

static const char *VARIANT_TAG[PIN_VARIANTS] = {"sep", "all", "2p"};
static const char *VARIANT_WHAT[PIN_VARIANTS] = {
    "crba + nonLinearEffects + forwardKinematics + updateFramePlacement + computeFrameJacobian + "
    "getFrameClassicalAcceleration",
    "computeAllTerms + updateFramePlacement + getFrameJacobian + getFrameClassicalAcceleration",
    "two passes: crba (WORLD convention) + updateFramePlacement + getFrameJacobian, then "
    "nonLinearEffects + the hand's classical acceleration from its joint's v and a_gf, gravity "
    "added back"};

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

// One call at state k (a cold call under callgrind); the same toggle name as bench_measured.
extern "C" __attribute__((noinline)) void bench_measured_at(Variant *v, int k) { v->run(k, 1); }

// ---- cache eviction (the cold variants) ----------------------------------------------------

static std::vector<unsigned> g_evict_buf;  // --evict-mb MB, one write per 64-byte line

// 128 kB of straight-line code (one-byte nops): executed once, it pushes the step's code out of
// the L1 instruction cache (and the decoded-instruction cache) as other code would.
static __attribute__((noinline)) void evict_code() {
#if defined(__x86_64__) || defined(__i386__)
  __asm__ volatile(".rept 131072\n\tnop\n\t.endr");
#endif
}

static __attribute__((noinline)) void evict_caches() {
  for (size_t i = 0; i < g_evict_buf.size(); i += 16) g_evict_buf[i] += 1u;
  evict_code();
}

// One call per repetition after the eviction; only the call is timed.
static void run_group_cold(std::vector<Variant *> &vs, int reps) {
  for (Variant *v : vs) {
    for (int i = 0; i < 3; ++i) v->run(0, 1);
    v->K = 1;
  }
  unsigned long long seed = 0x2545F4914F6CDD1Dull;
  std::vector<size_t> order(vs.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  for (int rep = 0; rep < reps; ++rep) {
    for (size_t i = order.size(); i > 1; --i) {
      seed = seed * 6364136223846793005ull + 1442695040888963407ull;
      std::swap(order[i - 1], order[(seed >> 33) % i]);
    }
    for (size_t idx : order) {
      Variant &v = *vs[idx];
      evict_caches();
      double t0 = now_ns();
      v.run(rep, 1);
      double t1 = now_ns();
      v.ns.push_back(t1 - t0);
    }
  }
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
  std::vector<std::string> step_sys, structure_sys, kernel_sets;
  std::vector<std::string> groups = {"bundle", "dynamics", "terms", "step", "step_cold",
                                     "structure"};
  int reps = 1000, calls = 1000, cpu = -1, evict_mb = 16;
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
    else if (a == "--kernels") kernel_sets = split(val());
    else if (a == "--evict-mb") evict_mb = std::atoi(val().c_str());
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
  g_evict_buf.assign(static_cast<size_t>(evict_mb) << 18, 0u);  // MB of 4-byte words
  const std::vector<PinApi> apis = pin_apis();
  char err[512] = {0};
  std::map<std::string, SysRun> sys;
  // A system and its states; a twin (the composed step, name <data_name>_pcg) reads the data
  // files of data_name and has no Pinocchio side of its own.
  auto need = [&](const std::string &name, const std::string &data_name = "") -> SysRun & {
    auto it = sys.find(name);
    if (it != sys.end()) return it->second;
    SysRun &s = sys[name];
    s.gen = find_system(name);
    if (!s.gen) throw std::runtime_error("system not linked into the harness: " + name);
    const std::string dn = data_name.empty() ? name : data_name;
    s.st = read_states(data + "/" + dn + ".states");
    if (s.st.n != s.gen->n || s.st.r != s.gen->r)
      throw std::runtime_error(name + ": states do not match the generated system");
    s.ctx = s.gen->create(s.st.S, s.st.theta.data(), s.st.dtheta.data(), s.st.f_h.data(), err,
                          sizeof err);
    if (!s.ctx) throw std::runtime_error(name + ": " + err);
    for (const PinApi &api : apis) {
      if (!data_name.empty()) break;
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
  js.num("evict_mb", evict_mb);
  js.str("pinocchio_builds", [&] {
    std::string t;
    for (auto &a : apis) t += std::string(t.empty() ? "" : ",") + a.tag;
    return t;
  }());
  js.close();
  js.open("checks");

  ArmStates arm;
  auto want = [&](const char *g) {
    return std::find(groups.begin(), groups.end(), g) != groups.end();
  };
  const bool want_bundle = want("bundle"), want_dynamics = want("dynamics"),
             want_terms = want("terms"), want_step = want("step"), want_cold = want("step_cold"),
             want_structure = want("structure");
  static double o_T[16], o_J[6 * 64], o_Jd[6], o_D[64 * 64], o_E[64], o_tau[64];
  // the kernel sets (pcg_* first are Pinocchio's code generation, gen_* the generator's)
  std::vector<std::pair<const bench_kernels *, void *>> ksets;
  if (kernel_sets.empty())  // default: every set linked in
    for (int i = 0; i < g_kernels.n; ++i) kernel_sets.push_back(g_kernels.items[i]->name);
  for (const std::string &k : kernel_sets) {
    const bench_kernels *t = find_kernels(k);
    if (!t) {
      std::fprintf(stderr, "bench_harness: kernel set not linked in: %s\n", k.c_str());
      return 1;
    }
    void *c = t->create();
    if (!c) {
      std::fprintf(stderr, "bench_harness: out of memory\n");
      return 1;
    }
    ksets.emplace_back(t, c);
  }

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
      // cross-check of a bundle against the generated one at every state
      auto check = [&](const std::string &name,
                       const std::function<void(const double *, const double *, double *,
                                                double *, double *, double *, double *)> &f) {
        Diff dT, dJ, dA, dD, dE;
        static double T[16], J[6 * 64], Jd[6], D[64 * 64], E[64];
        for (int k = 0; k < arm.S; ++k) {
          const double *x = &arm.qqd[static_cast<size_t>(k) * 2 * n0];
          g->arm0_bundle(ctx, x, x + n0, o_T, o_J, o_Jd, o_D, o_E);
          f(x, x + n0, T, J, Jd, D, E);
          dT.add(o_T, T, 16);
          dJ.add(o_J, J, 6 * n0);
          dA.add(o_Jd, Jd, 6);
          dD.add(o_D, D, n0 * n0);
          dE.add(o_E, E, n0);
        }
        js.open("bundle_" + name);
        js.num("states", arm.S);
        js.num("T", dT.rel());
        js.num("J", dJ.rel());
        js.num("Jdqd", dA.rel());
        js.num("D", dD.rel());
        js.num("E", dE.rel());
        js.close();
      };
      for (auto &pp : s.pin) {
        for (int var = 0; var < PIN_VARIANTS; ++var) {
          const PinApi *api = pp.first;
          void *p = pp.second;
          Variant w;
          w.group = "bundle";
          w.name = std::string(api->tag) + "_" + VARIANT_TAG[var];
          w.what = VARIANT_WHAT[var];
          w.run = [api, p, var, A](int k0, int K) {
            api->bundle_batch(p, 0, var, A->qqd.data(), A->S, k0, K);
          };
          all.push_back(w);
          check(w.name, [api, p, var](const double *q, const double *qd, double *T, double *J,
                                      double *Jd, double *D, double *E) {
            api->bundle(p, 0, var, q, qd, T, J, Jd, D, E);
          });
        }
      }
      for (auto &kk : ksets) {
        const bench_kernels *t = kk.first;
        void *c = kk.second;
        if (std::strncmp(t->name, "pcg_", 4) != 0 || t->n != n0) continue;
        Variant w;
        w.group = "bundle";
        w.name = "pcg_bundle";
        w.what = std::string(t->name) + "_bundle: Pinocchio's two passes on casadi::SX, emitted "
                 "by CasADi (CSE)";
        w.run = [t, c, A](int k0, int K) {
          int st = k0 % A->S;
          for (int k = 0; k < K; ++k) {
            const double *x = &A->qqd[static_cast<size_t>(st) * 2 * A->n];
            t->bundle(c, x, x + A->n, o_T, o_J, o_Jd, o_D, o_E);
            if (++st == A->S) st = 0;
          }
        };
        all.push_back(w);
        check(w.name, [t, c](const double *q, const double *qd, double *T, double *J,
                             double *Jd, double *D, double *E) {
          t->bundle(c, q, qd, T, J, Jd, D, E);
        });
      }
    }
    // ---- group "dynamics": per-arm D + E and inverse dynamics (arm 0 of the bundle system)
    if (want_dynamics && !bundle_sys.empty() && !ksets.empty()) {
      SysRun &s = need(bundle_sys);
      if (arm.S == 0) arm = read_arm_states(data + "/arm_states.txt");
      ArmStates *A = &arm;
      const int n0 = arm.n;
      // the accelerations: state k's are state k + 1's velocities (within +-2 rad/s^2)
      static std::vector<double> qdd;
      qdd.resize(static_cast<size_t>(arm.S) * n0);
      for (int k = 0; k < arm.S; ++k)
        for (int j = 0; j < n0; ++j)
          qdd[static_cast<size_t>(k) * n0 + j] =
              arm.qqd[static_cast<size_t>((k + 1) % arm.S) * 2 * n0 + n0 + j];
      typedef std::function<void(const double *, const double *, const double *, double *,
                                 double *, double *)>
          DynFn;  // (q, qd, qdd) -> D, E, tau
      struct Dyn {
        std::string name, what;
        int kind;  // PIN_DYN_DE or PIN_DYN_ID
        DynFn f;
      };
      std::vector<Dyn> dyn;
      for (auto &kk : ksets) {
        const bench_kernels *t = kk.first;
        void *c = kk.second;
        if (t->n != n0) continue;
        const std::string tag = std::strncmp(t->name, "pcg_", 4) == 0 ? "pcg" : "gen";
        dyn.push_back({tag + "_DE", std::string(t->name) + "_DE (one function)", PIN_DYN_DE,
                       [t, c](const double *q, const double *qd, const double *, double *D,
                              double *E, double *) { t->de(c, q, qd, D, E); }});
        dyn.push_back({tag + "_D_E", std::string(t->name) + "_D then _E (two functions)",
                       PIN_DYN_DE,
                       [t, c](const double *q, const double *qd, const double *, double *D,
                              double *E, double *) { t->d_then_e(c, q, qd, D, E); }});
        dyn.push_back({tag + "_ID", std::string(t->name) + "_ID (inverse dynamics)", PIN_DYN_ID,
                       [t, c](const double *q, const double *qd, const double *a, double *,
                              double *, double *tau) { t->id(c, q, qd, a, tau); }});
      }
      for (auto &pp : s.pin) {
        const PinApi *api = pp.first;
        void *p = pp.second;
        for (int kind = PIN_DYN_DE; kind <= PIN_DYN_ID; ++kind)
          dyn.push_back({std::string(api->tag) + (kind == PIN_DYN_DE ? "_DE" : "_ID"),
                         kind == PIN_DYN_DE ? "crba + nonLinearEffects (library)"
                                            : "rnea (library)",
                         kind, [api, p, kind](const double *q, const double *qd, const double *a,
                                              double *D, double *E, double *tau) {
                           api->dynamics(p, 0, kind, q, qd, a, D, E, tau);
                         }});
      }
      // every variant against the first of its kind (the generator's when linked in)
      const Dyn *ref[2] = {nullptr, nullptr};
      for (const Dyn &d : dyn)
        if (!ref[d.kind]) ref[d.kind] = &d;
      for (const Dyn &d : dyn)
        if (d.name == (d.kind == PIN_DYN_DE ? "gen_DE" : "gen_ID")) ref[d.kind] = &d;
      static double D1[64 * 64], E1[64], t1[64], D2[64 * 64], E2[64], t2[64];
      for (const Dyn &d : dyn) {
        Variant v;
        v.group = "dynamics";
        v.name = d.name;
        v.what = d.what;
        const DynFn f = d.f;
        v.run = [f, A](int k0, int K) {
          int st = k0 % A->S;
          for (int k = 0; k < K; ++k) {
            const double *x = &A->qqd[static_cast<size_t>(st) * 2 * A->n];
            f(x, x + A->n, &qdd[static_cast<size_t>(st) * A->n], o_D, o_E, o_tau);
            if (++st == A->S) st = 0;
          }
        };
        all.push_back(v);
        Diff dD, dE;
        for (int k = 0; k < arm.S; ++k) {
          const double *x = &arm.qqd[static_cast<size_t>(k) * 2 * n0];
          const double *a = &qdd[static_cast<size_t>(k) * n0];
          ref[d.kind]->f(x, x + n0, a, D1, E1, t1);
          d.f(x, x + n0, a, D2, E2, t2);
          if (d.kind == PIN_DYN_DE) {
            dD.add(D1, D2, static_cast<size_t>(n0 * n0));
            dE.add(E1, E2, static_cast<size_t>(n0));
          } else {
            dE.add(t1, t2, static_cast<size_t>(n0));
          }
        }
        js.open("dynamics_" + d.name);
        js.str("against", ref[d.kind]->name);
        js.num("states", arm.S);
        if (d.kind == PIN_DYN_DE) {
          js.num("D", dD.rel());
          js.num("E", dE.rel());
        } else {
          js.num("tau", dE.rel());
        }
        js.close();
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
    // ---- groups "step" (warm) and "step_cold": the runtime's control step for each system,
    // the same step composed from Pinocchio-codegen kernels (system <name>_pcg, when linked in)
    // and r Pinocchio bundles; cold: the steps and the two-pass bundles
    if (want_step || want_cold) {
      for (const std::string &name : step_sys) {
        SysRun &s = need(name);
        const bench_system *g = s.gen;
        void *ctx = s.ctx;
        const std::string r = "(r = " + std::to_string(g->r) + ")";
        std::vector<std::pair<Variant, bool>> vs;  // variant, also cold
        Variant v;
        v.name = "gen_step_" + name;
        v.what = std::string(g->name) + "_ctrl_step " + r;
        v.run = [g, ctx](int k0, int K) { g->step_batch(ctx, k0, K); };
        vs.emplace_back(v, true);
        if (g->bundles_batch) {
          // the floor of any step built on the per-arm bundles: the r bundles alone, generated
          Variant f;
          f.name = "gen_bundles_" + name;
          f.what = std::string("the r generated per-arm bundles (") + g->name + "_arm0_bundle) " + r;
          f.run = [g, ctx](int k0, int K) { g->bundles_batch(ctx, k0, K); };
          vs.emplace_back(f, true);
        }
        // the twins: <name>_pcg (composed from Pinocchio-codegen bundles) and <name>_pin (the
        // law's per-arm part on Pinocchio's C++ API, its models loaded before its first step)
        for (const char *tag : {"pcg", "pin"}) {
          const std::string twin = name + "_" + tag;
          if (!find_system(twin)) continue;
          if (std::string(tag) == "pin") {
            const bench_pin_step *ps = find_pin_step(twin);
            if (!ps || !ps->load((data + "/" + name + ".sys").c_str(), err, sizeof err))
              throw std::runtime_error(twin + ": the Pinocchio side did not load: " + err);
          }
          SysRun &t = need(twin, name);
          const bench_system *gp = t.gen;
          void *cp = t.ctx;
          Variant w;
          w.name = std::string(tag) + "_step_" + name;
          w.what = std::string(gp->name) + "_ctrl_step: the same runtime step, measure and " +
                   (std::string(tag) == "pcg"
                        ? "control composed from Pinocchio-codegen bundles "
                        : "control's per-arm part on Pinocchio's C++ API (pin_step.cpp) ") +
                   r;
          w.run = [gp, cp](int k0, int K) { gp->step_batch(cp, k0, K); };
          vs.emplace_back(w, true);
          // torque for torque from fresh controllers over the same inputs (before any timing)
          void *fresh = g->create(s.st.S, s.st.theta.data(), s.st.dtheta.data(), s.st.f_h.data(),
                                  err, sizeof err);
          if (!fresh) throw std::runtime_error(name + ": " + err);
          Diff dt;
          std::vector<double> ta(static_cast<size_t>(g->n)), tb(static_cast<size_t>(g->n));
          int rc = 0;
          for (int k = 0; k < s.st.S; ++k) {
            rc |= g->step_at(fresh, k, ta.data());
            rc |= gp->step_at(cp, k, tb.data());
            dt.add(ta.data(), tb.data(), ta.size());
          }
          js.open(std::string("step_") + tag + "_" + name);
          js.num("states", s.st.S);
          js.num("tau", dt.rel());
          js.num("faults", rc);
          js.close();
        }
        States *st = &s.st;
        for (auto &pp : s.pin) {
          for (int var = 0; var < PIN_VARIANTS; ++var) {
            const PinApi *api = pp.first;
            void *p = pp.second;
            Variant b;
            b.name = std::string(api->tag) + "_" + VARIANT_TAG[var] + "_bundles_" + name;
            b.what = std::string("the r per-arm Pinocchio bundles, ") + VARIANT_TAG[var] + " " + r;
            b.run = [api, p, var, st](int k0, int K) {
              api->bundles_batch(p, var, st->theta.data(), st->dtheta.data(), st->S, k0, K);
            };
            vs.emplace_back(b, var == PIN_TWO_PASS);
          }
        }
        for (auto &vc : vs) {
          if (want_step) {
            Variant w = vc.first;
            w.group = "step";
            all.push_back(w);
          }
          if (want_cold && vc.second) {
            Variant w = vc.first;
            w.group = "step_cold";
            w.name = "cold_" + w.name;
            w.what += ", one call after evicting the caches";
            all.push_back(w);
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
        if (v.group == "step_cold") {
          for (int c = 0; c < calls; ++c) {
            evict_caches();
            bench_measured_at(&v, c);
          }
        } else {
          bench_measured(&v, calls);
        }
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
    if (vs.empty()) continue;
    if (grp == "step_cold")
      run_group_cold(vs, reps);
    else
      run_group(vs, reps, target_us * 1e3);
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
