/* bench.h: the C interface between the pieces of the benchmark harness (issue 7).
 *
 *   harness.cpp       main: reads the data files, runs the interleaved timing groups, prints JSON
 *   bench_system.c    per generated system (compiled once per prefix): the generated model and
 *                     the C runtime behind a uniform table of function pointers, self-registered
 *                     (also the step composed from Pinocchio-codegen kernels, <prefix>_pcg)
 *   bench_kernels.c   per set of per-arm kernels emitted by CasADi (Pinocchio-codegen pcg_*,
 *                     the generator's gen_*), self-registered likewise
 *   pin_terms.cpp     Pinocchio C++ side: the same per-arm quantities and the system terms from
 *                     Pinocchio's algorithms plus an Eigen composition of docs/model.md's block
 *                     formulas.
 *                     Compiled twice: pinlib_* (against libpinocchio_default, with
 *                     PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION as Pinocchio's CMake config sets it)
 *                     and pinhdr_* (every template instantiated in our translation unit at our
 *                     flags, inside a shared object that exports only pinhdr_*).
 *   pin_step.cpp      the law's per-arm part by Pinocchio's C++ API (pinstep_*, in a shared
 *                     object like pinhdr), and bench_pin_step.c per twin system <prefix>_pin:
 *                     its measure, control and control_dls on it, self-registered likewise
 *
 * All matrices are column-major, as in the generated C.
 */
#ifndef MULTIARM_BENCH_H
#define MULTIARM_BENCH_H

#ifdef __cplusplus
extern "C" {
#endif

/* ---- one generated system (bench_system.c) ---------------------------------------------- */

enum {
  BENCH_TERM_H = 0,        /* <prefix>_H */
  BENCH_TERM_L = 1,        /* <prefix>_L (sigma = 0) */
  BENCH_TERM_J = 2,        /* <prefix>_J */
  BENCH_TERM_JDQD = 3,     /* <prefix>_Jdot_qdot */
  BENCH_TERM_ALL4 = 4,     /* the four above, one after the other */
  BENCH_TERM_CONTROL = 5,  /* the law from the state: <prefix>_measure (step terms) + <prefix>_control */
  BENCH_TERM_ARM_TERMS = 6, /* <prefix>_arm_terms (all per-arm terms, world frame) */
  /* The structure experiment (systems built with an expanded kernel, see bench.py): */
  BENCH_TERM_MEASURE_CONTROL = 7, /* <prefix>_measure + <prefix>_control, as the step calls them */
  BENCH_TERM_X_SEPARATE = 8,      /* the same two, each expanded to one SX function (CSE) */
  BENCH_TERM_X_FUSED = 9          /* measure and control in one expanded SX function (CSE) */
};

typedef struct bench_system {
  const char *name;
  int r, n, nu;
  /* The system's states (S of them: theta, dtheta, f_h per state, packed) -> context, or NULL
   * with a message. Builds the controller inputs: references near the measured values. */
  void *(*create)(int S, const double *theta, const double *dtheta, const double *f_h,
                  char *err, int errlen);
  /* K control steps, states k0, k0+1, ... (mod S). */
  void (*step_batch)(void *ctx, int k0, int K);
  /* K calls of one system term (BENCH_TERM_*), states k0, ... (mod S). */
  void (*terms_batch)(void *ctx, int which, int k0, int K);
  /* Outputs at state k, for the cross-check: H (n x 6r), L (n), J (6r x n), Jdot_qdot (6r). */
  void (*terms_at)(void *ctx, int k, double *H, double *L, double *J, double *Jdqd);
  /* The generated per-arm bundle of arm 0: T (16), J (6 x n0), Jdqd (6), D (n0 x n0), E (n0). */
  void (*arm0_bundle)(void *ctx, const double *q, const double *qd, double *T, double *J,
                      double *Jdqd, double *D, double *E);
  /* Steps taken, steps that ended faulted (then reset), steps on the damped path, saturated. */
  void (*step_stats)(void *ctx, long *steps, long *faults, long *damped, long *saturated);
  /* One step at state k: the commanded torque (n), for the smoke check. */
  int (*step_at)(void *ctx, int k, double *tau);
  /* 1 when the expanded kernels of the structure experiment are linked in; then the largest
   * relative difference of their outputs from measure + control over all states. */
  int has_expanded;
  double (*expanded_check)(void *ctx);
  /* K times the r generated per-arm bundles (T, J_i, Jdot_i qd_i, D_i, E_i, each arm in its base
   * frame) at states k0, ... (mod S): the per-arm quantities the Pinocchio bundles give, by the
   * generated code, the floor of any step built on them. NULL unless every arm is arm 0's type. */
  void (*bundles_batch)(void *ctx, int k0, int K);
} bench_system;

void bench_register(const bench_system *s);

/* ---- one set of per-arm kernels emitted by CasADi (bench_kernels.c) ----------------------- */

typedef struct bench_kernels {
  const char *name; /* pcg_<type> (Pinocchio's templates on casadi::SX) or gen_<type> */
  int n;            /* joints */
  void *(*create)(void);
  void (*bundle)(void *ctx, const double *q, const double *qd, double *T, double *J,
                 double *Jdqd, double *D, double *E);
  void (*de)(void *ctx, const double *q, const double *qd, double *D, double *E);
  void (*d_then_e)(void *ctx, const double *q, const double *qd, double *D, double *E);
  void (*id)(void *ctx, const double *q, const double *qd, const double *qdd, double *tau);
} bench_kernels;

void bench_register_kernels(const bench_kernels *k);

/* ---- the step on Pinocchio's C++ API (pin_step.cpp, bench_pin_step.c) -------------------- */

/* Values of one arm's share of the step terms (pin_step.cpp's layout). */
#define PINSTEP_ARM_TERMS 87

/* The models of a system's model file (generator/bench/run.py, system_model_text), or NULL with
 * a message; six-joint arms only. */
void *pinstep_load(const char *path, char *err, int errlen);
int pinstep_r(void *ctx);
/* Arm i's measure: p_b (3), R_b (9), s_b (6), f_b (6), the manipulability w and its terms
 * (PINSTEP_ARM_TERMS), from q, qd (6 each) and the hand's wrench f_h (hand axes). */
void pinstep_arm_measure(void *ctx, int i, const double *q, const double *qd, const double *f_h,
                         double *p_b, double *R_b, double *s_b, double *f_b, double *w,
                         double *terms);
/* Arm i's tau_pm = tau_p + tau_m and tau_f (6 each) from its terms and the object level's
 * w_p,i, y_f,i, m_x, n_r; damping NULL: the exact inverse, else the damped one at lambda. */
void pinstep_arm_torque(void *ctx, int i, const double *terms, const double *w_p,
                        const double *y_f, const double *m_x, const double *n_r,
                        const double *damping, double *tau_pm, double *tau_f);

typedef struct bench_pin_step {
  const char *name; /* the twin system's prefix, <prefix>_pin */
  int (*load)(const char *sys_path, char *err, int errlen); /* 1, or 0 with a message */
} bench_pin_step;

void bench_register_pin_step(const bench_pin_step *s);

/* ---- Pinocchio side (pin_terms.cpp), two builds: pinlib_* and pinhdr_* -------------------- */

enum { PIN_SEPARATE = 0, PIN_ALL_TERMS = 1, PIN_TWO_PASS = 2, PIN_VARIANTS = 3 };
enum { PIN_DYN_DE = 0, PIN_DYN_ID = 1 }; /* crba + nonLinearEffects; rnea */

#define BENCH_PIN_DECLARE(P)                                                                    \
  void *P##_load(const char *path, char *err, int errlen);                                     \
  int P##_r(void *sys);                                                                        \
  int P##_n(void *sys);                                                                        \
  const char *P##_name(void *sys);                                                             \
  /* Per-arm bundle of arm `arm` in its base frame: T, J (world-aligned at the hand origin),   \
   * Jdot qd (classical acceleration), D (symmetric, with armature), E (nle). */                \
  void P##_bundle(void *sys, int arm, int variant, const double *q, const double *qd,         \
                  double *T, double *J, double *Jdqd, double *D, double *E);                   \
  /* K bundles of arm `arm` over packed states [q qd] (S of them), states k0, ... (mod S). */  \
  void P##_bundle_batch(void *sys, int arm, int variant, const double *qqd, int S, int k0,     \
                        int K);                                                                \
  /* K times the bundles of all r arms at system states [theta dtheta] (S of them). */         \
  void P##_bundles_batch(void *sys, int variant, const double *th, const double *dth, int S,   \
                         int k0, int K);                                                       \
  /* Arm `arm`'s dynamics: PIN_DYN_DE -> D (symmetric), E; PIN_DYN_ID -> tau = rnea(q, qd,     \
   * qdd). The batch runs K of them over packed states [q qd] and accelerations qdd. */        \
  void P##_dynamics(void *sys, int arm, int kind, const double *q, const double *qd,           \
                    const double *qdd, double *D, double *E, double *tau);                     \
  void P##_dynamics_batch(void *sys, int arm, int kind, const double *qqd, const double *qdd,  \
                          int S, int k0, int K);                                               \
  /* H, L (sigma = 0), J, Jdot qd of the system: per-arm Pinocchio + Eigen composition. */      \
  void P##_terms(void *sys, int variant, const double *theta, const double *dtheta, double *H, \
                 double *L, double *J, double *Jdqd);                                          \
  void P##_terms_batch(void *sys, int variant, const double *th, const double *dth, int S,     \
                       int k0, int K);

BENCH_PIN_DECLARE(pinlib)
BENCH_PIN_DECLARE(pinhdr)

#ifdef __cplusplus
}
#endif

#endif /* MULTIARM_BENCH_H */
