/* bench_system.c: one generated system behind the uniform table of bench.h.
 *
 * Compiled once per system with the runtime's configuration macros
 *   -DMULTIARM_PREFIX=ring2_puma560 -DMULTIARM_PREFIX_UPPER=RING2_PUMA560
 *   -DMULTIARM_MODEL_HEADER='"ring2_puma560.h"'
 * Its functions are static and a constructor registers the table with the
 * harness, so any number of systems link into one binary.
 *
 * The controller inputs of state k: theta, dtheta, f_h from the data file (consistent
 * closed-chain states); references near what the state measures (z_d = z_c + 2e-3,
 * u_d = u_c + 1e-2, du_d = 5e-2, h_d = h_c +- 0.5 alternating over the states, so the force
 * integral stays bounded), so every step takes the normal path (measure, errors, Psi,
 * control) and none faults; step_stats reports what happened.
 *
 * With -DBENCH_EXPANDED (and MULTIARM_X_HEADER naming <prefix>_x.h), the structure experiment
 * of bench.py is linked in as well: <prefix>_xmeasure and <prefix>_xcontrol (the generated
 * measure and control, each expanded to a single SX function with CSE) and <prefix>_xfused
 * (both in one SX function, so the per-arm terms are computed once per arm).
 */
#include <stdlib.h>
#include <string.h>

#include "bench.h"
#include "multiarm_runtime.h"

#ifdef BENCH_EXPANDED
#include MULTIARM_X_HEADER
#define X_FN(name) MA_CAT(MULTIARM_PREFIX, MA_CAT(_x, name))
#endif

typedef MA(real) real;
static const real bench_payload[MA_NPAYLOAD] = MA_DIM(PAYLOAD_DEFAULT); /* the description's object */

typedef struct {
  MA(controller) ctrl;
  MA(ctrl_scratch) scratch; /* the controller's */
  MA(ctrl_params) params;
  MA(work) work;           /* H, L, J, Jdot_qdot, arm_terms, the bundles */
  MA(step_work) step_work; /* measure, control */
  int S;
  MA(ctrl_input) *in;
  MA(ctrl_output) out;
  real sigma[MA_N], x_p[MA_NU], x_f[MA_NU];
  real H[MA_N * MA_NU], L[MA_N], J[MA_NU * MA_N], Jdqd[MA_NU];
  real tau_pm[MA_N], tau_f[MA_N];
  real p_h[3 * MA_R], J_h[6 * MA_R * MA_N], Jdqd_h[6 * MA_R], D[MA_N * MA_N], E[MA_N];
  long steps, faults, damped, saturated;
  /* measure outputs (structure experiment) */
  real z[MA_NU], R_a[9], u[MA_NU], h[MA_NU], w[MA_R], terms[MA_DIM(NTERMS)];
#ifdef BENCH_EXPANDED
  const double *xarg[16];
  double *xres[16];
  int xiw[64];
  double *xw;
#endif
} ctx_t;

static void *create(int S, const double *theta, const double *dtheta, const double *f_h,
                    char *err, int errlen) {
  ctx_t *c;
  int k, i;
  real sdot0[6] = {0, 0, 0, 0, 0, 0};
  real R_a[9], w[MA_R];
  if (S <= 0) {
    strncpy(err, "no states", (size_t)errlen);
    return NULL;
  }
  c = (ctx_t *)calloc(1, sizeof *c);
  c->in = (MA(ctrl_input) *)calloc((size_t)S, sizeof *c->in);
  if (!c->in) {
    strncpy(err, "out of memory", (size_t)errlen);
    free(c);
    return NULL;
  }
  c->S = S;
  MA(ctrl_defaults)(&c->params);
  if (MA(ctrl_init)(&c->ctrl, &c->scratch) != MA_CTRL_OK ||
      MA(ctrl_commit)(&c->ctrl, &c->params) != MA_CTRL_OK) {
    strncpy(err, "ctrl_init/commit failed", (size_t)errlen);
    return NULL;
  }
  for (k = 0; k < S; ++k) {
    MA(ctrl_input) *in = &c->in[k];
    real z[MA_NU], u[MA_NU], h[MA_NU];
    for (i = 0; i < MA_N; ++i) {
      in->theta[i] = (real)theta[(size_t)k * MA_N + i];
      in->dtheta[i] = (real)dtheta[(size_t)k * MA_N + i];
    }
    for (i = 0; i < MA_NU; ++i) in->f_h[i] = (real)f_h[(size_t)k * MA_NU + i];
    MA(measure)(in->theta, in->dtheta, in->f_h, sdot0, bench_payload, z, R_a, u, h, w, c->terms,
                &c->step_work);
    for (i = 0; i < MA_NU; ++i) {
      in->z_d[i] = z[i] + (real)2e-3;
      in->u_d[i] = u[i] + (real)1e-2;
      in->du_d[i] = (real)5e-2;
      in->h_d[i] = h[i] + (real)((k & 1) ? -0.5 : 0.5); /* the integral stays bounded */
    }
  }
  for (i = 0; i < MA_NU; ++i) {
    c->x_p[i] = (real)(0.1 * ((i % 7) - 3));
    c->x_f[i] = (real)(0.5 * ((i % 5) - 2));
  }
#ifdef BENCH_EXPANDED
  {
    int sz_arg, sz_res, sz_iw[3], sz_w[3], total;
    X_FN(fused_work)(&sz_arg, &sz_res, &sz_iw[0], &sz_w[0]);
    X_FN(measure_work)(&sz_arg, &sz_res, &sz_iw[1], &sz_w[1]);
    X_FN(control_work)(&sz_arg, &sz_res, &sz_iw[2], &sz_w[2]);
    total = sz_w[0] > sz_w[1] ? sz_w[0] : sz_w[1];
    total = total > sz_w[2] ? total : sz_w[2];
    for (i = 0; i < 3; ++i) {
      if (sz_iw[i] > 64) {
        strncpy(err, "expanded kernels need more integer work than provided", (size_t)errlen);
        return NULL;
      }
    }
    c->xw = (double *)calloc((size_t)total + 1, sizeof(double));
  }
#endif
  return c;
}

static void account(ctx_t *c, int rc) {
  c->steps++;
  if (c->out.status & MA_CTRL_DAMPED) c->damped++;
  if (c->out.status & MA_CTRL_SATURATED) c->saturated++;
  if (rc != MA_CTRL_OK) {
    c->faults++;
    MA(ctrl_reset)(&c->ctrl);
  }
}

static void step_batch(void *vc, int k0, int K) {
  ctx_t *c = (ctx_t *)vc;
  int k, s = k0 % c->S;
  for (k = 0; k < K; ++k) {
    int rc = MA(ctrl_step)(&c->ctrl, &c->in[s], &c->out);
    account(c, rc);
    if (++s == c->S) s = 0;
  }
}

static int step_at(void *vc, int k, double *tau) {
  ctx_t *c = (ctx_t *)vc;
  int i, rc = MA(ctrl_step)(&c->ctrl, &c->in[k % c->S], &c->out);
  account(c, rc);
  for (i = 0; i < MA_N; ++i) tau[i] = (double)c->out.tau[i];
  return rc;
}

#ifdef BENCH_EXPANDED
static void x_measure(ctx_t *c, const MA(ctrl_input) *in) {
  c->xarg[0] = in->theta; c->xarg[1] = in->dtheta; c->xarg[2] = in->f_h; c->xarg[3] = in->du_d;
  c->xarg[4] = bench_payload;
  c->xres[0] = c->z; c->xres[1] = c->R_a; c->xres[2] = c->u; c->xres[3] = c->h; c->xres[4] = c->w;
  c->xres[5] = c->terms;
  X_FN(measure)(c->xarg, c->xres, c->xiw, c->xw, 0);
}
static void x_control(ctx_t *c) {
  c->xarg[0] = c->terms; c->xarg[1] = c->sigma; c->xarg[2] = c->x_p; c->xarg[3] = c->x_f;
  c->xarg[4] = bench_payload;
  c->xres[0] = c->tau_pm; c->xres[1] = c->tau_f;
  X_FN(control)(c->xarg, c->xres, c->xiw, c->xw, 0);
}
static void x_fused(ctx_t *c, const MA(ctrl_input) *in) {
  c->xarg[0] = in->theta; c->xarg[1] = in->dtheta; c->xarg[2] = c->sigma; c->xarg[3] = in->f_h;
  c->xarg[4] = in->du_d; c->xarg[5] = c->x_p; c->xarg[6] = c->x_f;
  c->xres[0] = c->z; c->xres[1] = c->R_a; c->xres[2] = c->u; c->xres[3] = c->h; c->xres[4] = c->w;
  c->xres[5] = c->tau_pm; c->xres[6] = c->tau_f;
  X_FN(fused)(c->xarg, c->xres, c->xiw, c->xw, 0);
}
#endif

static void one_term(ctx_t *c, int which, const MA(ctrl_input) *in) {
  switch (which) {
    case BENCH_TERM_MEASURE_CONTROL:
      MA(measure)(in->theta, in->dtheta, in->f_h, in->du_d, bench_payload, c->z, c->R_a, c->u,
                  c->h, c->w, c->terms, &c->step_work);
      MA(control)(c->terms, c->sigma, c->x_p, c->x_f, bench_payload, c->tau_pm, c->tau_f,
                  &c->step_work);
      break;
#ifdef BENCH_EXPANDED
    case BENCH_TERM_X_SEPARATE:
      x_measure(c, in);
      x_control(c);
      break;
    case BENCH_TERM_X_FUSED: x_fused(c, in); break;
#endif
    case BENCH_TERM_H: MA(H)(in->theta, bench_payload, c->H, &c->work); break;
    case BENCH_TERM_L: MA(L)(in->theta, in->dtheta, c->sigma, bench_payload, c->L, &c->work); break;
    case BENCH_TERM_J: MA(J)(in->theta, c->J, &c->work); break;
    case BENCH_TERM_JDQD: MA(Jdot_qdot)(in->theta, in->dtheta, c->Jdqd, &c->work); break;
    case BENCH_TERM_ALL4:
      MA(H)(in->theta, bench_payload, c->H, &c->work);
      MA(L)(in->theta, in->dtheta, c->sigma, bench_payload, c->L, &c->work);
      MA(J)(in->theta, c->J, &c->work);
      MA(Jdot_qdot)(in->theta, in->dtheta, c->Jdqd, &c->work);
      break;
    case BENCH_TERM_CONTROL: /* the law's torques from the state: the step terms, then control */
      MA(measure)(in->theta, in->dtheta, NULL, NULL, bench_payload, NULL, NULL, NULL, NULL, NULL,
                  c->terms, &c->step_work);
      MA(control)(c->terms, c->sigma, c->x_p, c->x_f, bench_payload, c->tau_pm, c->tau_f,
                  &c->step_work);
      break;
    case BENCH_TERM_ARM_TERMS:
      MA(arm_terms)(in->theta, in->dtheta, c->p_h, c->J_h, c->Jdqd_h, c->D, c->E, &c->work);
      break;
    default: break;
  }
}

static void terms_batch(void *vc, int which, int k0, int K) {
  ctx_t *c = (ctx_t *)vc;
  int k, s = k0 % c->S;
  for (k = 0; k < K; ++k) {
    one_term(c, which, &c->in[s]);
    if (++s == c->S) s = 0;
  }
}

static void terms_at(void *vc, int k, double *H, double *L, double *J, double *Jdqd) {
  ctx_t *c = (ctx_t *)vc;
  int i;
  one_term(c, BENCH_TERM_ALL4, &c->in[k % c->S]);
  for (i = 0; i < MA_N * MA_NU; ++i) H[i] = (double)c->H[i];
  for (i = 0; i < MA_N; ++i) L[i] = (double)c->L[i];
  for (i = 0; i < MA_NU * MA_N; ++i) J[i] = (double)c->J[i];
  for (i = 0; i < MA_NU; ++i) Jdqd[i] = (double)c->Jdqd[i];
}

#define N0 MA_DIM(N_ARM0)

static void arm0_bundle(void *vc, const double *q, const double *qd, double *T, double *J,
                        double *Jdqd, double *D, double *E) {
  ctx_t *c = (ctx_t *)vc;
#if MA_DIM(SINGLE_PRECISION)
  real qr[N0], qdr[N0], Tr[16], Jr[6 * N0], Jdr[6], Dr[N0 * N0], Er[N0];
  int i;
  for (i = 0; i < N0; ++i) { qr[i] = (real)q[i]; qdr[i] = (real)qd[i]; }
  MA(arm0_bundle)(qr, qdr, Tr, Jr, Jdr, Dr, Er, &c->work);
  for (i = 0; i < 16; ++i) T[i] = Tr[i];
  for (i = 0; i < 6 * N0; ++i) J[i] = Jr[i];
  for (i = 0; i < 6; ++i) Jdqd[i] = Jdr[i];
  for (i = 0; i < N0 * N0; ++i) D[i] = Dr[i];
  for (i = 0; i < N0; ++i) E[i] = Er[i];
#else
  /* double: the generated function reads and writes the caller's arrays directly */
  MA(arm0_bundle)(q, qd, T, J, Jdqd, D, E, &c->work);
#endif
}

/* Every arm's bundle by arm 0's generated function: the same shared kernel each arm's own
 * wrapper calls when the arm types agree (checked in bundles_usable). */
static void bundles_batch(void *vc, int k0, int K) {
  static const int offset[MA_R] = MA_DIM(ARM_OFFSETS);
  ctx_t *c = (ctx_t *)vc;
  real T[16], J[6 * N0], Jd[6], D[N0 * N0], E[N0];
  int k, i, s = k0 % c->S;
  for (k = 0; k < K; ++k) {
    for (i = 0; i < MA_R; ++i)
      MA(arm0_bundle)(c->in[s].theta + offset[i], c->in[s].dtheta + offset[i], T, J, Jd, D, E,
                      &c->work);
    if (++s == c->S) s = 0;
  }
}

static int bundles_usable(void) {
  static const int joints[MA_R] = MA_DIM(ARM_JOINTS);
  int i;
  for (i = 0; i < MA_R; ++i)
    if (joints[i] != N0) return 0;
  return 1; /* joint counts only: the bench's step systems (rings of PUMA 560 and
             * dual_puma560_rod) repeat one arm type */
}

static void step_stats(void *vc, long *steps, long *faults, long *damped, long *saturated) {
  ctx_t *c = (ctx_t *)vc;
  *steps = c->steps;
  *faults = c->faults;
  *damped = c->damped;
  *saturated = c->saturated;
}

/* Largest relative difference between the expanded kernels and measure + control. */
static double expanded_check(void *vc) {
#ifdef BENCH_EXPANDED
  ctx_t *c = (ctx_t *)vc;
  enum { M = 2 * MA_NU + 9 + MA_NU + MA_R + 2 * MA_N };
  static real ref[M], got[M];
  double worst = 0, scale = 0;
  int k, v, i;
  for (k = 0; k < c->S; ++k) {
    for (v = 0; v < 3; ++v) {
      real *dst = v == 0 ? ref : got;
      int o = 0;
      one_term(c, v == 0 ? BENCH_TERM_MEASURE_CONTROL : (v == 1 ? BENCH_TERM_X_SEPARATE
                                                               : BENCH_TERM_X_FUSED),
               &c->in[k]);
      for (i = 0; i < MA_NU; ++i) dst[o++] = c->z[i];
      for (i = 0; i < 9; ++i) dst[o++] = c->R_a[i];
      for (i = 0; i < MA_NU; ++i) dst[o++] = c->u[i];
      for (i = 0; i < MA_NU; ++i) dst[o++] = c->h[i];
      for (i = 0; i < MA_R; ++i) dst[o++] = c->w[i];
      for (i = 0; i < MA_N; ++i) dst[o++] = c->tau_pm[i];
      for (i = 0; i < MA_N; ++i) dst[o++] = c->tau_f[i];
      if (v == 0) continue;
      for (i = 0; i < M; ++i) {
        double d = (double)ref[i] - (double)got[i];
        if (d < 0) d = -d;
        if (d > worst) worst = d;
        if ((ref[i] < 0 ? -ref[i] : ref[i]) > scale) scale = ref[i] < 0 ? -ref[i] : ref[i];
      }
    }
  }
  return scale > 0 ? worst / scale : worst;
#else
  (void)vc;
  return -1;
#endif
}

#ifdef BENCH_EXPANDED
#define HAS_EXPANDED 1
#else
#define HAS_EXPANDED 0
#endif

#define STR_(x) #x
#define STR(x) STR_(x)

static bench_system desc = {STR(MULTIARM_PREFIX), MA_R, MA_N, MA_NU, create, step_batch,
                            terms_batch, terms_at, arm0_bundle, step_stats, step_at,
                            HAS_EXPANDED, expanded_check, NULL};

__attribute__((constructor)) static void register_system(void) {
  if (bundles_usable()) desc.bundles_batch = bundles_batch;
  bench_register(&desc);
}
