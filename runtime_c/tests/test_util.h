/* test_util.h: checks and a nominal state shared by the runtime's C tests (stdio allowed here). */
#ifndef MULTIARM_TEST_UTIL_H
#define MULTIARM_TEST_UTIL_H

#include "multiarm_runtime.h"

#include <float.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

typedef MA(real) real;
typedef MA(controller) controller;
typedef MA(ctrl_input) ctrl_input;
typedef MA(ctrl_output) ctrl_output;
typedef MA(ctrl_params) ctrl_params;

/* The caller's buffers of every controller of a test: one scratch for all (it carries nothing
 * from one call to the next, so controllers stepped in turn share it, as the header allows)
 * and the calibrations' sums. */
static MA(ctrl_scratch) t_scratch;
static MA(tare_sums) t_tare;
static MA(payload_sums) t_payload;
static MA(friction_sums) t_friction;

#if MA_DIM(SINGLE_PRECISION)
#define T_REAL_MAX FLT_MAX
#define T_REAL_MIN FLT_MIN
#define T_TOL 2e-3
#else
#define T_REAL_MAX DBL_MAX
#define T_REAL_MIN DBL_MIN
#define T_TOL 1e-8
#endif

static int t_checks = 0, t_failures = 0;

#define CHECK(cond, ...)                                                   \
  do {                                                                     \
    ++t_checks;                                                            \
    if (!(cond)) {                                                         \
      ++t_failures;                                                        \
      fprintf(stderr, "FAIL %s:%d: (%s) ", __FILE__, __LINE__, #cond);     \
      fprintf(stderr, __VA_ARGS__);                                        \
      fputc('\n', stderr);                                                 \
    }                                                                      \
  } while (0)

/* A test that ran no check has shown nothing (e.g. zero reference vectors): it fails. */
static inline int t_report(const char *name) {
  printf("%s: %d checks, %d failures\n", name, t_checks, t_failures);
  if (t_checks == 0) fprintf(stderr, "FAIL %s: no check ran\n", name);
  return t_failures == 0 && t_checks > 0 ? 0 : 1;
}

static inline int t_all_finite(const real *x, int n) {
  int i;
  for (i = 0; i < n; ++i)
    if (!isfinite(x[i])) return 0;
  return 1;
}

static inline int t_all_zero(const real *x, int n) {
  int i;
  for (i = 0; i < n; ++i)
    if (x[i] != (real)0) return 0;
  return 1;
}

/* max |a - b| / max(max |b|, floor) */
static inline double t_rel_err(const real *a, const real *b, int n, double floor_) {
  double e = 0.0, s = floor_;
  int i;
  for (i = 0; i < n; ++i) {
    double d = fabs((double)a[i] - (double)b[i]);
    if (d > e || d != d) e = d;
    if (fabs((double)b[i]) > s) s = fabs((double)b[i]);
  }
  return e / s;
}

static inline real t_clamp(real x, real lim) {
  return x > lim ? lim : (x < -lim ? -lim : x);
}

/* ctrl_init with the shared scratch, and *p the defaults it put in c (unused by some tests). */
static inline int t_init(controller *c, ctrl_params *p) {
  int rc = MA(ctrl_init)(c, &t_scratch);
  MA(ctrl_params_get)(c, p);
  (void)t_tare, (void)t_payload, (void)t_friction;
  return rc;
}

/* A usable joint state: 40 % of the way through each joint's range (0.3 where the range is
 * unbounded), velocities small; wrist wrenches small. References: the measured pose plus a
 * small offset, zero velocity and acceleration, a small force reference. */
static inline void t_nominal_input(controller *c, ctrl_input *in) {
  int i;
  real z[MA_NU], R_a[9], u[MA_NU], h[MA_NU], w[MA_R];
  memset(in, 0, sizeof *in);
  for (i = 0; i < MA_N; ++i) {
    real lo = c->active.q_min[i], hi = c->active.q_max[i];
    in->theta[i] = (hi - lo < (real)100) ? lo + (real)0.4 * (hi - lo) : (real)0.3;
    in->dtheta[i] = (real)0.1 * (real)((i % 3) - 1);
  }
  for (i = 0; i < MA_NU; ++i) {
    in->f_h[i] = (real)(i % 5) - (real)2;
    in->h_d[i] = (real)0.5 * (real)((i % 4) - 1);
  }
  MA(measure)(in->theta, in->dtheta, in->f_h, in->du_d, c->active.payload, z, R_a, u, h, w,
              c->scratch->terms, &c->scratch->work);
  for (i = 0; i < MA_NU; ++i) in->z_d[i] = z[i] + (real)0.01;
}

#endif
