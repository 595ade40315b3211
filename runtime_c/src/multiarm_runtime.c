/* multiarm_runtime.c: the hybrid control law (7) around a generated model; see the header. */
#include "multiarm_runtime.h"

#include <float.h>
#include <math.h>
#include <stddef.h>

typedef MA(real) real;
#define C_(x) MA_DIM(C)(x)
#define M_(fn) MA_DIM(MATH)(fn)

/* ---- small helpers ------------------------------------------------------------------------- */

static int all_finite(const real *x, int n, real bound) {
  int i;
  for (i = 0; i < n; ++i) {
    if (!isfinite(x[i]) || M_(fabs)(x[i]) > bound) return 0;
  }
  return 1;
}

static int finite_nonneg(const real *x, int n) {
  int i;
  for (i = 0; i < n; ++i) {
    if (!isfinite(x[i]) || x[i] < C_(0.0)) return 0;
  }
  return 1;
}

static int finite_positive(const real *x, int n) {
  int i;
  for (i = 0; i < n; ++i) {
    if (!isfinite(x[i]) || x[i] <= C_(0.0)) return 0;
  }
  return 1;
}

/* R (column-major 3x3) times x, or its transpose. */
static void rot(const real *R, const real *x, real *y) {
  int i;
  for (i = 0; i < 3; ++i) y[i] = R[i] * x[0] + R[i + 3] * x[1] + R[i + 6] * x[2];
}

static void rot_t(const real *R, const real *x, real *y) {
  int i;
  for (i = 0; i < 3; ++i) y[i] = R[3 * i] * x[0] + R[3 * i + 1] * x[1] + R[3 * i + 2] * x[2];
}

/* exp([phi]x), Rodrigues, column-major. */
static void exp_so3(const real *phi, real *R) {
  real t2 = phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2];
  real t = M_(sqrt)(t2), a, b;
  real k[9];
  int i, j, m;
  if (t < C_(1e-6)) {
    a = C_(1.0) - t2 / C_(6.0);
    b = C_(0.5) - t2 / C_(24.0);
  } else {
    a = M_(sin)(t) / t;
    b = (C_(1.0) - M_(cos)(t)) / t2;
  }
  /* k = [phi]x, column-major */
  k[0] = C_(0.0); k[1] = phi[2]; k[2] = -phi[1];
  k[3] = -phi[2]; k[4] = C_(0.0); k[5] = phi[0];
  k[6] = phi[1]; k[7] = -phi[0]; k[8] = C_(0.0);
  for (j = 0; j < 3; ++j) {
    for (i = 0; i < 3; ++i) {
      real kk = C_(0.0);
      for (m = 0; m < 3; ++m) kk += k[i + 3 * m] * k[m + 3 * j];
      R[i + 3 * j] = (i == j ? C_(1.0) : C_(0.0)) + a * k[i + 3 * j] + b * kk;
    }
  }
}

/* Rotation vector of R (angle < pi). */
static void log_so3(const real *R, real *phi) {
  real v[3], s, c, theta, k;
  int i;
  v[0] = C_(0.5) * (R[5] - R[7]);
  v[1] = C_(0.5) * (R[6] - R[2]);
  v[2] = C_(0.5) * (R[1] - R[3]);
  s = M_(sqrt)(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  c = C_(0.5) * (R[0] + R[4] + R[8] - C_(1.0));
  if (c > C_(1.0)) c = C_(1.0);
  if (c < C_(-1.0)) c = C_(-1.0);
  theta = M_(atan2)(s, c);
  if (c >= C_(0.0)) {
    /* theta <= pi/2: the axis from the antisymmetric part, theta / sin(theta) by its series
     * near 0 (where s -> 0 and v carries the whole rotation) */
    k = s < C_(1e-6) ? C_(1.0) + theta * theta / C_(6.0) : theta / s;
    for (i = 0; i < 3; ++i) phi[i] = k * v[i];
    return;
  }
  {
    /* theta > pi/2: v = sin(theta) a loses the axis as theta -> pi, but the symmetric part
     * does not: (R + R^T) / 2 = c I + (1 - c) a a^T. Take the largest diagonal entry for the
     * pivot a_p, the other components from the off-diagonal entries, and the sign of a from v
     * (either sign is right at theta = pi exactly). */
    real a[3], n2, dot;
    int p = 0, j;
    for (i = 1; i < 3; ++i) if (R[4 * i] > R[4 * p]) p = i;
    a[p] = M_(sqrt)(M_(fmax)((R[4 * p] - c) / (C_(1.0) - c), C_(0.0)));
    for (j = 0; j < 3; ++j)
      if (j != p) a[j] = (R[p + 3 * j] + R[j + 3 * p]) / (C_(2.0) * (C_(1.0) - c) * a[p]);
    n2 = M_(sqrt)(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
    dot = a[0] * v[0] + a[1] * v[1] + a[2] * v[2];
    k = (dot < C_(0.0) ? -theta : theta) / n2;
    for (i = 0; i < 3; ++i) phi[i] = k * a[i];
  }
}

/* Rotation-error vector log(exp(phi_d) exp(phi_c)^T) (world axes). */
static void rotation_error(const real *phi_d, const real *phi_c, real *e) {
  real Rd[9], Rc[9], Re[9];
  int i, j, m;
  exp_so3(phi_d, Rd);
  exp_so3(phi_c, Rc);
  for (j = 0; j < 3; ++j) {
    for (i = 0; i < 3; ++i) {
      real acc = C_(0.0);
      for (m = 0; m < 3; ++m) acc += Rd[i + 3 * m] * Rc[j + 3 * m];
      Re[i + 3 * j] = acc;
    }
  }
  log_so3(Re, e);
}

/* y = R diag(s) R^T x for one 3-vector; selected = 1 keeps the direction. */
static void select3(const real *R, const int *s, const real *x, real *y) {
  real t[3];
  int i;
  rot_t(R, x, t);
  for (i = 0; i < 3; ++i) t[i] = s[i] ? t[i] : C_(0.0);
  rot(R, t, y);
}

/* Psi x (position part) into xp and Psi_bar x into xf, block by block (docs/model.md#selection-matrices). */
static void apply_psi(const MA(controller) *c, const real *R_a, const real *x, real *psi_x) {
  int k;
  select3(c->R_e, c->s_e, x, psi_x);
  select3(c->R_e, c->s_e + 3, x + 3, psi_x + 3);
  for (k = 0; k < 2 * (MA_R - 1); ++k) select3(R_a, c->s_i + 3 * k, x + 6 + 3 * k, psi_x + 6 + 3 * k);
}

/* ---- parameters ------------------------------------------------------------------------------ */

static const real q_lower[MA_N] = MA_DIM(JOINT_LOWER);
static const real q_upper[MA_N] = MA_DIM(JOINT_UPPER);
/* The descriptions' joint torque and speed limits; 1e9 stands for "none given". */
static const real tau_limit[MA_N] = MA_DIM(TAU_MAX);
static const real qd_limit[MA_N] = MA_DIM(QD_MAX);
static const real home_default[MA_N] = MA_DIM(HOME);
static const real payload_default[MA_NPAYLOAD] = MA_DIM(PAYLOAD_DEFAULT);
static const real gravity[3] = MA_DIM(GRAVITY);
#define LIMIT_NONE C_(1e9)
#define TAU_MAX_FALLBACK C_(500.0)
#define QD_MAX_FALLBACK C_(20.0)
#define DEFAULT_DAMPING C_(0.05)
#define DEFAULT_HOLD_DAMPING C_(5.0)
#define TWO_PI C_(6.283185307179586)

int MA(ctrl_init)(MA(controller) *c) {
  int i;
  if (!c) return MA_CTRL_ERR_NULL;
  for (i = 0; i < MA_NU; ++i) {
    c->kp[i] = C_(400.0);
    c->kd[i] = C_(40.0);
    c->kf[i] = C_(1.0);
    c->ki[i] = C_(5.0);
    c->kv[i] = C_(0.0);
    c->integral_max[i] = C_(50.0);
    c->f_h_bias[i] = C_(0.0);
    c->f_h_cutoff[i] = C_(0.0);
    c->tare_mean[i] = C_(0.0);
  }
  c->tare_count = 0;
  c->tare_active = 0;
  c->dob_cutoff = C_(0.0);
  c->dob_delay = 0;
  for (i = 0; i < MA_NPAYLOAD; ++i) c->payload[i] = payload_default[i];
  for (i = 0; i < 16; ++i) c->ident_ata[i] = C_(0.0);
  for (i = 0; i < 4; ++i) c->ident_atb[i] = C_(0.0);
  c->ident_btb[0] = c->ident_btb[1] = C_(0.0);
  c->ident_count = 0;
  c->ident_active = 0;
  for (i = 0; i < 6; ++i) c->s_e[i] = (i == 2) ? 0 : 1;
  for (i = 0; i < (int)(sizeof c->s_i / sizeof c->s_i[0]); ++i) c->s_i[i] = 0;
  for (i = 0; i < 9; ++i) c->R_e[i] = (i % 4 == 0) ? C_(1.0) : C_(0.0);
  c->dt = C_(0.007);
  for (i = 0; i < MA_N; ++i) {
    c->tau_max[i] = tau_limit[i] < LIMIT_NONE ? tau_limit[i] : TAU_MAX_FALLBACK;
    c->q_min[i] = q_lower[i];
    c->q_max[i] = q_upper[i];
    c->qd_max[i] = qd_limit[i] < LIMIT_NONE ? qd_limit[i] : QD_MAX_FALLBACK;
    c->dob_max[i] = C_(0.5) * c->tau_max[i];
    c->ns_kp[i] = C_(0.0);
    c->ns_kd[i] = C_(0.0);
    c->ns_home[i] = home_default[i];
  }
  c->manipulability_min = C_(0.01);
  c->damping = DEFAULT_DAMPING;
  c->f_max = C_(5000.0);
  c->ref_max = C_(1e6);
  c->hold_damping = DEFAULT_HOLD_DAMPING;
  MA(ctrl_reset)(c);
  return MA_CTRL_OK;
}

static int is_rotation(const real *R) {
  int i, j, m;
  real det;
  for (i = 0; i < 3; ++i) {
    for (j = 0; j < 3; ++j) {
      real dotp = C_(0.0);
      for (m = 0; m < 3; ++m) dotp += R[m + 3 * i] * R[m + 3 * j];
      if (!isfinite(dotp) || M_(fabs)(dotp - (i == j ? C_(1.0) : C_(0.0))) > C_(1e-4)) return 0;
    }
  }
  det = R[0] * (R[4] * R[8] - R[7] * R[5]) - R[3] * (R[1] * R[8] - R[7] * R[2])
      + R[6] * (R[1] * R[5] - R[4] * R[2]);
  return det > C_(0.0);
}

/* The payload checks: finite; m > 0; |c| <= MA_PAYLOAD_COM_MAX; the inertia I (about the
 * centre of mass) positive definite by Sylvester's criterion (leading minors > 0) and within
 * the triangle inequality, which holds exactly when S = tr(I)/2 I3 - I (the second moment of
 * the mass distribution, integral of r r^T dm) is positive semi-definite: its eigenvalues are
 * (I_2 + I_3 - I_1)/2 etc. for principal moments I_k. S is checked by all its principal
 * minors (>= -tol s^k, s = tr(I)/2, tol = MA_PAYLOAD_TRIANGLE_TOL). */
int MA(ctrl_payload_valid)(const real p[MA_NPAYLOAD]) {
  real m[9], sm[9], s, tol, c2, d2, d3;
  int i, j;
  if (!p) return 0;
  for (i = 0; i < MA_NPAYLOAD; ++i) if (!isfinite(p[i])) return 0;
  if (!(p[0] > C_(0.0))) return 0;
  c2 = p[1] * p[1] + p[2] * p[2] + p[3] * p[3];
  if (!(c2 <= C_(MA_PAYLOAD_COM_MAX) * C_(MA_PAYLOAD_COM_MAX))) return 0;
  /* column-major [[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]] */
  m[0] = p[4]; m[4] = p[5]; m[8] = p[6];
  m[1] = m[3] = p[7];
  m[2] = m[6] = p[8];
  m[5] = m[7] = p[9];
  d2 = m[0] * m[4] - m[1] * m[1];
  d3 = m[0] * (m[4] * m[8] - m[5] * m[5]) - m[3] * (m[1] * m[8] - m[5] * m[2])
     + m[6] * (m[1] * m[5] - m[4] * m[2]);
  if (!(m[0] > C_(0.0)) || !(d2 > C_(0.0)) || !(d3 > C_(0.0))) return 0;
  s = C_(0.5) * (m[0] + m[4] + m[8]);
  for (j = 0; j < 3; ++j)
    for (i = 0; i < 3; ++i) sm[i + 3 * j] = (i == j ? s : C_(0.0)) - m[i + 3 * j];
  tol = C_(MA_PAYLOAD_TRIANGLE_TOL);
  for (i = 0; i < 3; ++i) {
    if (sm[4 * i] < -tol * s) return 0;
    for (j = i + 1; j < 3; ++j)
      if (sm[4 * i] * sm[4 * j] - sm[i + 3 * j] * sm[i + 3 * j] < -tol * s * s) return 0;
  }
  d3 = sm[0] * (sm[4] * sm[8] - sm[5] * sm[5]) - sm[3] * (sm[1] * sm[8] - sm[5] * sm[2])
     + sm[6] * (sm[1] * sm[5] - sm[4] * sm[2]);
  if (d3 < -tol * s * s * s) return 0;
  return 1;
}

MA(real) MA(ctrl_damping_min)(void) {
#if MA_DIM(SINGLE_PRECISION)
  const real u = C_(0.5) * FLT_EPSILON;
#else
  const real u = C_(0.5) * DBL_EPSILON;
#endif
  const real c = C_(294.0);
  return M_(sqrt)((c + (real)MA_DIM(N_ARM_MAX)) * u * MA_DIM(JJT_NORM_MAX) / (C_(1.0) - c * u));
}

int MA(ctrl_validate)(const MA(controller) *c) {
  int i;
  if (!c) return MA_CTRL_ERR_NULL;
  if (!finite_nonneg(c->kp, MA_NU) || !finite_nonneg(c->kd, MA_NU) ||
      !finite_nonneg(c->kf, MA_NU) || !finite_nonneg(c->ki, MA_NU) ||
      !finite_nonneg(c->kv, MA_NU) || !finite_nonneg(&c->hold_damping, 1) ||
      !finite_nonneg(c->ns_kp, MA_N) || !finite_nonneg(c->ns_kd, MA_N))
    return MA_CTRL_ERR_GAIN;
  if (!finite_positive(&c->dt, 1)) return MA_CTRL_ERR_PERIOD;
  if (!finite_positive(c->tau_max, MA_N) || !finite_positive(c->integral_max, MA_NU) ||
      !finite_positive(c->qd_max, MA_N) || !finite_positive(&c->f_max, 1) ||
      !finite_positive(&c->ref_max, 1))
    return MA_CTRL_ERR_LIMIT;
  for (i = 0; i < MA_N; ++i) {
    if (!isfinite(c->q_min[i]) || !isfinite(c->q_max[i]) || c->q_min[i] >= c->q_max[i])
      return MA_CTRL_ERR_LIMIT;
    /* the posture must be reachable where the term acts (a narrowed range keeps the default
     * valid while the term is off) */
    if (!isfinite(c->ns_home[i]) ||
        ((c->ns_kp[i] != C_(0.0) || c->ns_kd[i] != C_(0.0)) &&
         !(c->ns_home[i] >= c->q_min[i] && c->ns_home[i] <= c->q_max[i])))
      return MA_CTRL_ERR_LIMIT;
  }
  for (i = 0; i < 6; ++i) if (c->s_e[i] != 0 && c->s_e[i] != 1) return MA_CTRL_ERR_SELECTION;
  for (i = 0; i < MA_NU - 6; ++i) if (c->s_i[i] != 0 && c->s_i[i] != 1) return MA_CTRL_ERR_SELECTION;
  if (!is_rotation(c->R_e)) return MA_CTRL_ERR_FRAME;
  if (!finite_nonneg(&c->manipulability_min, 1) || !finite_positive(&c->damping, 1) ||
      c->damping < MA(ctrl_damping_min)())
    return MA_CTRL_ERR_SINGULAR;
  /* cutoff: 0 (off) up to the Nyquist frequency 1 / (2 dt); dt is valid here */
  if (!finite_nonneg(c->f_h_cutoff, MA_NU)) return MA_CTRL_ERR_FILTER;
  for (i = 0; i < MA_NU; ++i)
    if (c->f_h_cutoff[i] * c->dt > C_(0.5)) return MA_CTRL_ERR_FILTER;
  if (!all_finite(c->f_h_bias, MA_NU, c->f_max)) return MA_CTRL_ERR_BIAS;
  if (!finite_nonneg(&c->dob_cutoff, 1) || c->dob_cutoff * c->dt > C_(0.5) ||
      c->dob_delay < 0 || c->dob_delay > MA_DOB_HISTORY - 2 || !finite_positive(c->dob_max, MA_N))
    return MA_CTRL_ERR_OBSERVER;
  if (!MA(ctrl_payload_valid)(c->payload)) return MA_CTRL_ERR_PAYLOAD;
  return MA_CTRL_OK;
}

void MA(ctrl_reset)(MA(controller) *c) {
  int i;
  if (!c) return;
  for (i = 0; i < MA_NU; ++i) {
    c->integral[i] = C_(0.0);
    c->f_h_filtered[i] = C_(0.0);
  }
  c->filter_primed = 0;
  for (i = 0; i < MA_N; ++i) {
    int k;
    c->dob_estimate[i] = C_(0.0);
    c->dob_dtheta_prev[i] = C_(0.0);
    for (k = 0; k < MA_DOB_HISTORY; ++k) c->dob_tau_sent[k][i] = C_(0.0);
  }
  for (i = 0; i < MA_NU; ++i) c->dob_f_prev[i] = C_(0.0);
  c->dob_steps = 0;
  c->saturated_last = 0;
  c->fault = MA_CTRL_FAULT_NONE;
  c->status = 0u;
}

/* ---- tare ------------------------------------------------------------------------------------ */

int MA(ctrl_tare_begin)(MA(controller) *c) {
  int i;
  if (!c) return MA_CTRL_ERR_NULL;
  for (i = 0; i < MA_NU; ++i) c->tare_mean[i] = C_(0.0);
  c->tare_count = 0;
  c->tare_active = 1;
  return MA_CTRL_OK;
}

int MA(ctrl_tare_add)(MA(controller) *c, const real f_h_raw[MA_NU],
                      const real f_h_expected[MA_NU]) {
  static const real zeros[MA_NU] = {0};
  const real *e = f_h_expected ? f_h_expected : zeros;
  real k;
  int i;
  if (!c || !f_h_raw) return MA_CTRL_ERR_NULL;
  if (!c->tare_active || c->tare_count >= 0x7fffffff) return MA_CTRL_ERR_TARE;
  if (!all_finite(f_h_raw, MA_NU, c->f_max) || !all_finite(e, MA_NU, c->f_max))
    return MA_CTRL_ERR_TARE;
  /* running mean (no growing sum to lose precision in float) */
  c->tare_count += 1;
  k = (real)c->tare_count;
  for (i = 0; i < MA_NU; ++i) c->tare_mean[i] += ((f_h_raw[i] - e[i]) - c->tare_mean[i]) / k;
  return MA_CTRL_OK;
}

int MA(ctrl_tare_end)(MA(controller) *c) {
  int i, was_active, n;
  if (!c) return MA_CTRL_ERR_NULL;
  was_active = c->tare_active;
  n = c->tare_count;
  c->tare_active = 0;
  c->tare_count = 0;
  if (!was_active || n <= 0) return MA_CTRL_ERR_TARE;
  if (!all_finite(c->tare_mean, MA_NU, c->f_max)) return MA_CTRL_ERR_BIAS;
  for (i = 0; i < MA_NU; ++i) c->f_h_bias[i] = c->tare_mean[i];
  c->filter_primed = 0;
  return MA_CTRL_OK;
}

/* ---- payload identification ----------------------------------------------------------------- */

int MA(ctrl_payload_begin)(MA(controller) *c) {
  int i;
  if (!c) return MA_CTRL_ERR_NULL;
  for (i = 0; i < 16; ++i) c->ident_ata[i] = C_(0.0);
  for (i = 0; i < 4; ++i) c->ident_atb[i] = C_(0.0);
  c->ident_btb[0] = c->ident_btb[1] = C_(0.0);
  c->ident_count = 0;
  c->ident_active = 1;
  return MA_CTRL_OK;
}

/* One sample at rest: b = f_a (world, at O_a) from f_h - f_h_bias through the sensor map, R_a
 * from z; A = [-g 0; 0 [g]x R_a] (6 x 4, unknowns x = (m, m c)); running means of A^T A,
 * A^T b and |b|^2 (force and moment rows apart). */
int MA(ctrl_payload_add)(MA(controller) *c, const real theta[MA_N], const real f_h[MA_NU]) {
  static const real zeros[MA_N > 6 ? MA_N : 6] = {0};
  real f_corr[MA_NU], f_a[6], R_a[9], a[24], ata[16], atb[4], k;
  int i, j, m;
  if (!c || !theta || !f_h) return MA_CTRL_ERR_NULL;
  if (!c->ident_active || c->ident_count >= 0x7fffffff) return MA_CTRL_ERR_IDENT;
  for (i = 0; i < MA_N; ++i)
    if (!isfinite(theta[i]) || theta[i] < c->q_min[i] || theta[i] > c->q_max[i])
      return MA_CTRL_ERR_IDENT;
  if (!all_finite(f_h, MA_NU, c->f_max)) return MA_CTRL_ERR_IDENT;
  for (i = 0; i < MA_NU; ++i) f_corr[i] = f_h[i] - c->f_h_bias[i];
  /* f_a does not depend on the payload given to the sensor map (only h does) */
  MA(sensor)(theta, zeros, f_corr, zeros, c->payload, NULL, f_a, &c->work);
  MA(z)(theta, NULL, R_a, NULL, &c->work);
  /* A, column-major 6 x 4: column 0 = [-g; 0], columns 1..3 = [0; [g]x R_a] */
  for (i = 0; i < 24; ++i) a[i] = C_(0.0);
  for (i = 0; i < 3; ++i) a[i] = -gravity[i];
  for (j = 0; j < 3; ++j) {
    const real *r = R_a + 3 * j; /* column j of R_a; [g]x r = g x r */
    a[6 * (j + 1) + 3] = gravity[1] * r[2] - gravity[2] * r[1];
    a[6 * (j + 1) + 4] = gravity[2] * r[0] - gravity[0] * r[2];
    a[6 * (j + 1) + 5] = gravity[0] * r[1] - gravity[1] * r[0];
  }
  for (i = 0; i < 6; ++i) if (!isfinite(f_a[i])) return MA_CTRL_ERR_IDENT;
  for (j = 0; j < 4; ++j) {
    real acc = C_(0.0);
    for (m = 0; m < 6; ++m) acc += a[m + 6 * j] * f_a[m];
    atb[j] = acc;
    for (i = 0; i < 4; ++i) {
      acc = C_(0.0);
      for (m = 0; m < 6; ++m) acc += a[m + 6 * i] * a[m + 6 * j];
      ata[i + 4 * j] = acc;
    }
  }
  c->ident_count += 1;
  k = (real)c->ident_count;
  for (i = 0; i < 16; ++i) c->ident_ata[i] += (ata[i] - c->ident_ata[i]) / k;
  for (i = 0; i < 4; ++i) c->ident_atb[i] += (atb[i] - c->ident_atb[i]) / k;
  c->ident_btb[0] += ((f_a[0] * f_a[0] + f_a[1] * f_a[1] + f_a[2] * f_a[2]) - c->ident_btb[0]) / k;
  c->ident_btb[1] += ((f_a[3] * f_a[3] + f_a[4] * f_a[4] + f_a[5] * f_a[5]) - c->ident_btb[1]) / k;
  return MA_CTRL_OK;
}

/* Eigen-decomposition of a symmetric 4 x 4 (column-major, overwritten) by cyclic Jacobi
 * rotations: eigenvalues lam, eigenvectors in the columns of v. A' = J^T A J with
 * J(:,p) = c e_p - s e_q, J(:,q) = s e_p + c e_q, t = tan = sgn(th) / (|th| + sqrt(th^2 + 1)),
 * th = (a_qq - a_pp) / (2 a_pq), which zeros a_pq. Converges quadratically; 50 sweeps bound. */
static void sym_eig4(real *a, real *v, real *lam) {
  int sweep, p, q, k;
  for (k = 0; k < 16; ++k) v[k] = (k % 5 == 0) ? C_(1.0) : C_(0.0);
  for (sweep = 0; sweep < 50; ++sweep) {
    real off = C_(0.0), diag = C_(0.0);
    for (p = 0; p < 4; ++p) {
      diag += a[5 * p] * a[5 * p];
      for (q = p + 1; q < 4; ++q) off += a[p + 4 * q] * a[p + 4 * q];
    }
    if (!(off > C_(1e-30) * diag)) break;
    for (p = 0; p < 3; ++p) {
      for (q = p + 1; q < 4; ++q) {
        real apq = a[p + 4 * q], th, t, cs, sn;
        if (apq == C_(0.0)) continue;
        th = (a[5 * q] - a[5 * p]) / (C_(2.0) * apq);
        t = C_(1.0) / (M_(fabs)(th) + M_(sqrt)(th * th + C_(1.0)));
        if (th < C_(0.0)) t = -t;
        cs = C_(1.0) / M_(sqrt)(t * t + C_(1.0));
        sn = t * cs;
        for (k = 0; k < 4; ++k) { /* columns p, q */
          real akp = a[k + 4 * p], akq = a[k + 4 * q];
          a[k + 4 * p] = cs * akp - sn * akq;
          a[k + 4 * q] = sn * akp + cs * akq;
        }
        for (k = 0; k < 4; ++k) { /* rows p, q */
          real apk = a[p + 4 * k], aqk = a[q + 4 * k];
          a[p + 4 * k] = cs * apk - sn * aqk;
          a[q + 4 * k] = sn * apk + cs * aqk;
        }
        for (k = 0; k < 4; ++k) {
          real vkp = v[k + 4 * p], vkq = v[k + 4 * q];
          v[k + 4 * p] = cs * vkp - sn * vkq;
          v[k + 4 * q] = sn * vkp + cs * vkq;
        }
      }
    }
  }
  for (p = 0; p < 4; ++p) lam[p] = a[5 * p];
}

#define RANK_TOL C_(1e-9) /* eigenvalues below RANK_TOL * lambda_max count as zero */

int MA(ctrl_payload_end)(MA(controller) *c, MA(payload_estimate) *estimate) {
  real a[16], v[16], lam[4], x[4], lmax = C_(0.0), lmin, res_f, res_m, p_new[MA_NPAYLOAD], ratio;
  int i, j, n, rank = 0, was_active;
  MA(payload_estimate) est;
  if (!c) return MA_CTRL_ERR_NULL;
  was_active = c->ident_active;
  n = c->ident_count;
  c->ident_active = 0;
  c->ident_count = 0;
  est.mass = C_(0.0);
  for (i = 0; i < 3; ++i) est.com[i] = C_(0.0);
  est.condition = (real)INFINITY;
  est.rank = 0;
  est.samples = n;
  est.residual_force = est.residual_moment = C_(0.0);
  if (!was_active || n <= 0) {
    if (estimate) *estimate = est;
    return MA_CTRL_ERR_IDENT;
  }
  for (i = 0; i < 16; ++i) a[i] = c->ident_ata[i];
  sym_eig4(a, v, lam);
  for (i = 0; i < 4; ++i) if (lam[i] > lmax) lmax = lam[i];
  lmin = lmax;
  for (i = 0; i < 4; ++i) {
    if (lam[i] < lmin) lmin = lam[i];
    if (lam[i] > RANK_TOL * lmax) ++rank;
  }
  est.rank = rank;
  est.condition = (lmin > C_(0.0) && rank == 4) ? lmax / lmin : (real)INFINITY;
  /* x = sum over the non-zero eigenvalues of (v_k . A^T b / lam_k) v_k (minimum-norm) */
  for (i = 0; i < 4; ++i) x[i] = C_(0.0);
  for (j = 0; j < 4; ++j) {
    real proj = C_(0.0);
    if (!(lam[j] > RANK_TOL * lmax)) continue;
    for (i = 0; i < 4; ++i) proj += v[i + 4 * j] * c->ident_atb[i];
    for (i = 0; i < 4; ++i) x[i] += proj / lam[j] * v[i + 4 * j];
  }
  /* the mass alone: the force rows, -g m = F (the blocks of A^T A decouple) */
  est.mass = c->ident_ata[0] > C_(0.0) ? c->ident_atb[0] / c->ident_ata[0] : C_(0.0);
  /* mean squared residuals: |b|^2 - 2 x^T A^T b + x^T A^T A x, force and moment blocks */
  res_f = c->ident_btb[0] - C_(2.0) * x[0] * c->ident_atb[0] + x[0] * x[0] * c->ident_ata[0];
  res_m = c->ident_btb[1];
  for (i = 1; i < 4; ++i) {
    res_m -= C_(2.0) * x[i] * c->ident_atb[i];
    for (j = 1; j < 4; ++j) res_m += x[i] * c->ident_ata[i + 4 * j] * x[j];
  }
  est.residual_force = M_(sqrt)((res_f > C_(0.0) ? res_f : C_(0.0)) / C_(3.0));
  est.residual_moment = M_(sqrt)((res_m > C_(0.0) ? res_m : C_(0.0)) / C_(3.0));
  if (rank < 4 || !(est.condition <= C_(MA_PAYLOAD_COND_MAX))) {
    if (estimate) *estimate = est;
    return MA_CTRL_ERR_IDENT;
  }
  est.mass = x[0];
  for (i = 0; i < 3; ++i) est.com[i] = x[0] != C_(0.0) ? x[i + 1] / x[0] : C_(0.0);
  if (estimate) *estimate = est;
  /* the new payload: m, c; the inertia scaled by the mass ratio (not identifiable at rest) */
  ratio = x[0] / c->payload[0];
  p_new[0] = x[0];
  for (i = 0; i < 3; ++i) p_new[i + 1] = est.com[i];
  for (i = 4; i < MA_NPAYLOAD; ++i) p_new[i] = c->payload[i] * ratio;
  if (!isfinite(ratio) || !MA(ctrl_payload_valid)(p_new)) return MA_CTRL_ERR_PAYLOAD;
  for (i = 0; i < MA_NPAYLOAD; ++i) c->payload[i] = p_new[i];
  return MA_CTRL_OK;
}

/* ---- the step -------------------------------------------------------------------------------- */

/* The wrench the sensor map uses: x = raw - bias, then the first-order low-pass per component,
 * y = y_prev + a (x - y_prev), a = 1 - exp(-2 pi f_c dt) (y = x when unprimed or f_c = 0), for
 * the count components from first (f_raw and y hold those only). Writes y; the controller's filter state is committed by the caller. Returns 0 when a value
 * is not finite. */
static int filter_wrench(const MA(controller) *c, int first, int count, const real *f_raw,
                         real *y) {
  int j;
  for (j = 0; j < count; ++j) {
    const int i = first + j;
    real x = f_raw[j] - c->f_h_bias[i];
    real fc = c->f_h_cutoff[i];
    if (!c->filter_primed || fc == C_(0.0)) {
      y[j] = x;
    } else {
      real a = -M_(expm1)(-TWO_PI * fc * c->dt);
      real prev = c->f_h_filtered[i];
      y[j] = prev + a * (x - prev);
    }
    if (!isfinite(y[j])) return 0;
  }
  return 1;
}

static void clear(real *x, int n) {
  int i;
  for (i = 0; i < n; ++i) x[i] = C_(0.0);
}

/* tau = sat(tau_pm + tau_f - tau_d) for n joints with limits tau_max (*saturated set when one
 * is clipped). 0 at the first sum that is not finite (tau written up to it). */
static int saturate_torque(const real *tau_max, int n, const real *tau_pm, const real *tau_f,
                           const real *tau_d, real *tau, int *saturated) {
  int i;
  for (i = 0; i < n; ++i) {
    real t = tau_pm[i] + tau_f[i] - tau_d[i];
    if (!isfinite(t)) return 0;
    if (t > tau_max[i]) { t = tau_max[i]; *saturated = 1; }
    if (t < -tau_max[i]) { t = -tau_max[i]; *saturated = 1; }
    tau[i] = t;
  }
  return 1;
}

/* After a good step: the observer's joint state of joints o .. o+n-1 (the torque sent into the
 * history, the estimate, the velocity the next acceleration differences against). */
static void commit_observer_joints(MA(controller) *c, int o, int n, const real *tau,
                                   const real *dob_new, const real *dtheta) {
  int i, k;
  for (i = 0; i < n; ++i) {
    for (k = MA_DOB_HISTORY - 1; k > 0; --k)
      c->dob_tau_sent[k][o + i] = c->dob_tau_sent[k - 1][o + i];
    c->dob_tau_sent[0][o + i] = tau[i];
    c->dob_estimate[o + i] = dob_new[i];
    c->dob_dtheta_prev[o + i] = dtheta[i];
  }
}

/* The safe output. With a usable state: gravity hold, tau = L(theta, 0, 0) (arm gravity and
 * the object's weight shared through the closed chain) - hold_damping * dtheta, saturated.
 * Otherwise zero torque. Never non-finite. trusted = 0 (the parameters fail ctrl_validate):
 * the hold uses the model's own defaults (description payload and torque limits, default
 * damping), none of the controller's parameters. */
static void safe_output(MA(controller) *c, const MA(ctrl_input) *in, int state_ok, int trusted,
                        MA(ctrl_output) *out) {
  static const real zeros[MA_NU > MA_N ? MA_NU : MA_N] = {0};
  const real *payload = trusted ? c->payload : payload_default;
  const real hold = trusted ? c->hold_damping : DEFAULT_HOLD_DAMPING;
  real damping = trusted ? c->damping : DEFAULT_DAMPING;
  int i, ok = state_ok;
  if (!trusted) {
    const real floor_ = MA(ctrl_damping_min)();
    if (damping < floor_) damping = floor_;
  }
  clear(out->tau_pm, MA_N);
  clear(out->tau_f, MA_N);
  if (ok) {
    /* The damped inverse: at dtheta = 0 and sigma = 0 the inverse only meets zero vectors, so
     * L is the same, but it stays finite at an exactly singular J, where the exact inverse
     * gives 0 * Inf = NaN (and so zero torque instead of the hold). */
    MA(measure)(in->theta, zeros, zeros, zeros, payload, NULL, NULL, NULL, NULL, NULL,
                c->terms, &c->work);
    MA(control_dls)(c->terms, zeros, zeros, zeros, &damping, payload, out->tau_pm, NULL,
                    &c->work);
    for (i = 0; i < MA_N; ++i) {
      real t = out->tau_pm[i] - hold * in->dtheta[i];
      real lim = trusted ? c->tau_max[i]
                         : (tau_limit[i] < LIMIT_NONE ? tau_limit[i] : TAU_MAX_FALLBACK);
      if (!isfinite(t)) { ok = 0; break; }
      if (t > lim) t = lim;
      if (t < -lim) t = -lim;
      out->tau[i] = t;
    }
  }
  if (!ok) {
    clear(out->tau, MA_N);
    clear(out->tau_pm, MA_N);
    c->status |= MA_CTRL_ZERO;
  } else {
    c->status |= MA_CTRL_HOLD;
  }
}

/* theta within [q_min, q_max] and |dtheta| <= qd_max, all finite, for the count joints from
 * first (theta and dtheta hold those only); with trusted = 0 against the model's joint limits
 * and the default speed limit instead of the controller's. */
static int state_usable(const MA(controller) *c, int first, int count, const real *theta,
                        const real *dtheta, int trusted) {
  int j;
  for (j = 0; j < count; ++j) {
    const int i = first + j;
    const real lo = trusted ? c->q_min[i] : q_lower[i], hi = trusted ? c->q_max[i] : q_upper[i];
    const real qd = trusted ? c->qd_max[i]
                            : (qd_limit[i] < LIMIT_NONE ? qd_limit[i] : QD_MAX_FALLBACK);
    if (!isfinite(theta[j]) || theta[j] < lo || theta[j] > hi) return 0;
    if (!isfinite(dtheta[j]) || M_(fabs)(dtheta[j]) > qd) return 0;
  }
  return 1;
}

/* ---- disturbance observer -------------------------------------------------------------------- */

typedef int (*arm_rnea_fn)(const real *, const real *, const real *, real *, MA(work) *);

/* Arm k's new observer estimate dob_new (its joints only) from its raw disturbance tau_d,raw (see
 * the header), with terms the arm's step terms of this step and dtheta its velocities; the
 * estimate unchanged until the observer has the history it needs. 0 when a value is not finite
 * (the caller then faults). */
static int observe_arm(MA(controller) *c, int k, const real *terms, const real *dtheta,
                       real *dob_new) {
  static const arm_rnea_fn rnea[MA_R] = MA_DIM(ARM_RNEAS);
  static const int offset[MA_R] = MA_DIM(ARM_OFFSETS);
  static const int joints[MA_R] = MA_DIM(ARM_JOINTS);
  real a[MA_DIM(N_ARM_MAX)], tau[MA_DIM(N_ARM_MAX)], raw[MA_DIM(N_ARM_MAX)], b;
  /* every quantity at t_{k-1}: a centred there, the wrench sampled there, the torque the mean
   * of the two intervals around it */
  const real *tau_before = c->dob_tau_sent[c->dob_delay + 1];
  const real *tau_after = c->dob_tau_sent[c->dob_delay];
  const int o = offset[k], n = joints[k];
  const real *fk = c->dob_f_prev + 6 * k;
  int i, j;
  for (i = 0; i < n; ++i) dob_new[i] = c->dob_estimate[o + i];
  if (!(c->dob_cutoff > C_(0.0) && c->dob_steps > c->dob_delay + 1)) return 1;
  for (j = 0; j < MA_DIM(N_ARM_MAX); ++j)
    a[j] = j < n ? (dtheta[j] - c->dob_dtheta_prev[o + j]) / c->dt : C_(0.0);
  /* D a + E + J^T R_h f: one inverse dynamics at a against the hand's wrench */
  rnea[k](terms, a, fk, tau, &c->work);
  for (i = 0; i < n; ++i) {
    real v = tau[i] - C_(0.5) * (tau_before[o + i] + tau_after[o + i]);
    if (!isfinite(v)) return 0;
    raw[i] = v;
  }
  b = -M_(expm1)(-TWO_PI * c->dob_cutoff * c->dt);
  for (i = 0; i < n; ++i) {
    real v = dob_new[i] + b * (raw[i] - dob_new[i]);
    if (v > c->dob_max[o + i]) v = c->dob_max[o + i];
    if (v < -c->dob_max[o + i]) v = -c->dob_max[o + i];
    dob_new[i] = v;
  }
  return 1;
}

/* The null-space posture term's sigma (see the header). A joint whose two gains are 0 gets +0
 * exactly (not -0 * e), so the gain-0 controller passes the sigma = 0 of the paper's law. */
static void posture_sigma(const MA(controller) *c, int first, int count, const real *theta,
                          const real *dtheta, real *sigma) {
  int j;
  for (j = 0; j < count; ++j) {
    const int i = first + j;
    sigma[j] = (c->ns_kp[i] == C_(0.0) && c->ns_kd[i] == C_(0.0))
                   ? C_(0.0)
                   : -c->ns_kp[i] * (theta[j] - c->ns_home[i]) - c->ns_kd[i] * dtheta[j];
  }
}

/* The law's object-space part (equation 7, between the measurement and the torques): the
 * errors (rotation-error vectors, B_a = I), the force integral (clamped, frozen while the
 * output saturated: anti-windup) into integral_new, x_p = Psi [K_p e_z + K_d e_u + du_d] and
 * x_f = Psi_bar [K_f e_h + K_i int + K_v e_u + h_d]. Sets the integral's status flags. */
static void object_law(MA(controller) *c, const real *z_d, const real *u_d, const real *du_d,
                       const real *h_d, const real *z_c, const real *u_c, const real *h_c,
                       const real *R_a, int saturated_last, real *integral_new, real *x_p,
                       real *x_f) {
  real e_z[MA_NU], e_u[MA_NU], e_h[MA_NU], x[MA_NU];
  int i, k;
  for (k = 0; k < MA_R; ++k) {
    for (i = 0; i < 3; ++i) e_z[6 * k + i] = z_d[6 * k + i] - z_c[6 * k + i];
    rotation_error(z_d + 6 * k + 3, z_c + 6 * k + 3, e_z + 6 * k + 3);
  }
  for (i = 0; i < MA_NU; ++i) {
    e_u[i] = u_d[i] - u_c[i];
    e_h[i] = h_d[i] - h_c[i];
  }
  for (i = 0; i < MA_NU; ++i) {
    real v = c->integral[i];
    if (!saturated_last) v += e_h[i] * c->dt;
    if (v > c->integral_max[i]) { v = c->integral_max[i]; c->status |= MA_CTRL_INTEGRAL_CLAMPED; }
    if (v < -c->integral_max[i]) { v = -c->integral_max[i]; c->status |= MA_CTRL_INTEGRAL_CLAMPED; }
    integral_new[i] = v;
  }
  if (saturated_last) c->status |= MA_CTRL_INTEGRAL_FROZEN;
  for (i = 0; i < MA_NU; ++i) x[i] = c->kp[i] * e_z[i] + c->kd[i] * e_u[i] + du_d[i];
  apply_psi(c, R_a, x, x_p);
  for (i = 0; i < MA_NU; ++i)
    x[i] = c->kf[i] * e_h[i] + c->ki[i] * integral_new[i] + c->kv[i] * e_u[i] + h_d[i];
  apply_psi(c, R_a, x, x_f);
  for (i = 0; i < MA_NU; ++i) x_f[i] = x[i] - x_f[i];
}

int MA(ctrl_step)(MA(controller) *c, const MA(ctrl_input) *in, MA(ctrl_output) *out) {
  static const int offset[MA_R] = MA_DIM(ARM_OFFSETS);
  static const int nterms[MA_R] = MA_DIM(ARM_NTERMS);
  real sigma[MA_N];
  real x_p[MA_NU], x_f[MA_NU];
  real integral_new[MA_NU], dob_new[MA_N];
  int i, k, t, state_ok, trusted, damped = 0, saturated = 0, measured = 0;
  if (!c || !in || !out) return MA_CTRL_ERR_NULL;
  c->status = 0u;
  /* parameters changed since (or never passed) ctrl_validate never reach the law */
  trusted = MA(ctrl_validate)(c) == MA_CTRL_OK;
  state_ok = state_usable(c, 0, MA_N, in->theta, in->dtheta, trusted);
  if (c->fault == MA_CTRL_FAULT_NONE) {
    if (!trusted) c->fault = MA_CTRL_FAULT_PARAMS;
    else if (!state_ok) c->fault = MA_CTRL_FAULT_STATE;
    else if (!all_finite(in->f_h, MA_NU, c->f_max)) c->fault = MA_CTRL_FAULT_SENSOR;
    else if (!all_finite(in->z_d, MA_NU, c->ref_max) || !all_finite(in->u_d, MA_NU, c->ref_max) ||
             !all_finite(in->du_d, MA_NU, c->ref_max) || !all_finite(in->h_d, MA_NU, c->ref_max))
      c->fault = MA_CTRL_FAULT_REFERENCE;
  }
  /* the wrist wrenches: raw - bias, low-pass filtered (the state is committed at the end) */
  if (c->fault == MA_CTRL_FAULT_NONE && !filter_wrench(c, 0, MA_NU, in->f_h, out->f_h))
    c->fault = MA_CTRL_FAULT_SENSOR;
  if (c->fault == MA_CTRL_FAULT_NONE) {
    /* measured z, R_a, u, h, manipulability (the sensor map uses the desired acceleration) */
    MA(measure)(in->theta, in->dtheta, out->f_h, in->du_d, c->payload, out->z_c, out->R_a,
                out->u_c, out->h_c, out->manipulability, c->terms, &c->work);
    measured = 1;
    for (i = 0; i < MA_R; ++i) damped |= !(out->manipulability[i] >= c->manipulability_min);
    object_law(c, in->z_d, in->u_d, in->du_d, in->h_d, out->z_c, out->u_c, out->h_c, out->R_a,
               c->saturated_last, integral_new, x_p, x_f);
    posture_sigma(c, 0, MA_N, in->theta, in->dtheta, sigma);
    if (damped) {
      MA(control_dls)(c->terms, sigma, x_p, x_f, &c->damping, c->payload, out->tau_pm,
                      out->tau_f, &c->work);
      c->status |= MA_CTRL_DAMPED;
    } else {
      MA(control)(c->terms, sigma, x_p, x_f, c->payload, out->tau_pm, out->tau_f, &c->work);
    }
    /* the disturbance observer: estimate from the previous interval, then compensate (no
     * arm's estimate moves when one is not finite) */
    for (k = 0, t = 0; k < MA_R && c->fault == MA_CTRL_FAULT_NONE; t += nterms[k], ++k) {
      const int o = offset[k];
      if (!observe_arm(c, k, c->terms + t, in->dtheta + o, dob_new + o))
        c->fault = MA_CTRL_FAULT_NUMERIC;
    }
    if (c->fault != MA_CTRL_FAULT_NONE)
      for (i = 0; i < MA_N; ++i) dob_new[i] = c->dob_estimate[i];
    for (i = 0; i < MA_N; ++i) out->tau_d[i] = c->dob_cutoff > C_(0.0) ? dob_new[i] : C_(0.0);
    if (c->fault == MA_CTRL_FAULT_NONE &&
        !saturate_torque(c->tau_max, MA_N, out->tau_pm, out->tau_f, out->tau_d, out->tau,
                         &saturated))
      c->fault = MA_CTRL_FAULT_NUMERIC;
    if (c->fault == MA_CTRL_FAULT_NONE) {
      for (i = 0; i < MA_NU; ++i) {
        c->integral[i] = integral_new[i];
        c->f_h_filtered[i] = out->f_h[i];
      }
      c->filter_primed = 1;
      commit_observer_joints(c, 0, MA_N, out->tau, dob_new, in->dtheta);
      for (i = 0; i < MA_NU; ++i) c->dob_f_prev[i] = in->f_h[i] - c->f_h_bias[i];
      if (c->dob_steps < MA_DOB_HISTORY) ++c->dob_steps;
      c->saturated_last = saturated;
      if (saturated) c->status |= MA_CTRL_SATURATED;
    }
  }
  if (c->fault != MA_CTRL_FAULT_NONE) {
    if (!measured) {
      clear(out->z_c, MA_NU);
      clear(out->u_c, MA_NU);
      clear(out->h_c, MA_NU);
      clear(out->f_h, MA_NU);
      clear(out->R_a, 9);
      clear(out->manipulability, MA_R);
      clear(out->tau_d, MA_N);
    }
    safe_output(c, in, state_ok, trusted, out);
  }
  out->status = c->status;
  out->fault = c->fault;
  return c->fault == MA_CTRL_FAULT_NONE ? MA_CTRL_OK : MA_CTRL_FAULT;
}

/* ---- split mode: one board per arm (see the header) ------------------------------------------ */

typedef int (*arm_measure_fn)(const real *, const real *, const real *, real *, real *, real *,
                              real *, real *, real *, MA(work) *);
typedef int (*arm_torque_fn)(const real *, const real *, const real *, const real *,
                             const real *, const real *, real *, real *, MA(work) *);
typedef int (*arm_torque_dls_fn)(const real *, const real *, const real *, const real *,
                                 const real *, const real *, const real *, real *, real *,
                                 MA(work) *);

static const arm_measure_fn arm_measure[MA_R] = MA_DIM(ARM_MEASURES);
static const arm_torque_fn arm_torque[MA_R] = MA_DIM(ARM_TORQUES);
static const arm_torque_dls_fn arm_torque_dls[MA_R] = MA_DIM(ARM_TORQUES_DLS);
static const int arm_offset[MA_R] = MA_DIM(ARM_OFFSETS);
static const int arm_joints[MA_R] = MA_DIM(ARM_JOINTS);

#define MSG_FAULT_MASK 0xffu
#define MSG_SATURATED 0x100u

int MA(board_init)(MA(board) *b, int arm) {
  if (!b) return MA_CTRL_ERR_NULL;
  if (arm < 0 || arm >= MA_R) return MA_CTRL_ERR_ARM;
  MA(ctrl_init)(&b->c);
  b->arm = arm;
  b->seq = 0u;
  MA(board_reset)(b);
  return MA_CTRL_OK;
}

void MA(board_reset)(MA(board) *b) {
  if (!b) return;
  MA(ctrl_reset)(&b->c);
  b->measured = 0;
  b->state_ok = b->trusted = 0;
  clear(b->f_h, 6);
}

int MA(board_step_measure)(MA(board) *b, const MA(board_input) *in, MA(msg_up) *msg) {
  MA(controller) *c;
  int i, n;
  if (!b || !in || !msg) return MA_CTRL_ERR_NULL;
  c = &b->c;
  n = arm_joints[b->arm];
  c->status = 0u;
  b->trusted = MA(ctrl_validate)(c) == MA_CTRL_OK;
  b->state_ok = state_usable(c, arm_offset[b->arm], n, in->theta, in->dtheta, b->trusted);
  /* the checks of ctrl_step, on this arm's state and sensor (every board checks the references) */
  if (c->fault == MA_CTRL_FAULT_NONE) {
    if (!b->trusted) c->fault = MA_CTRL_FAULT_PARAMS;
    else if (!b->state_ok) c->fault = MA_CTRL_FAULT_STATE;
    else if (!all_finite(in->f_h, 6, c->f_max)) c->fault = MA_CTRL_FAULT_SENSOR;
    else if (!all_finite(in->z_d, MA_NU, c->ref_max) || !all_finite(in->u_d, MA_NU, c->ref_max) ||
             !all_finite(in->du_d, MA_NU, c->ref_max) || !all_finite(in->h_d, MA_NU, c->ref_max))
      c->fault = MA_CTRL_FAULT_REFERENCE;
  }
  if (c->fault == MA_CTRL_FAULT_NONE && !filter_wrench(c, 6 * b->arm, 6, in->f_h, b->f_h))
    c->fault = MA_CTRL_FAULT_SENSOR;
  clear(msg->data, MA_DIM(MSG_NREAL));
  if (c->fault == MA_CTRL_FAULT_NONE) {
    real *d = msg->data;
    arm_measure[b->arm](in->theta, in->dtheta, b->f_h, d + MA_DIM(MSG_P_B), d + MA_DIM(MSG_R_B),
                        d + MA_DIM(MSG_S_B), d + MA_DIM(MSG_F_B), d + MA_DIM(MSG_W), b->terms,
                        &c->work);
    for (i = 0; i < MA_DIM(MSG_NREAL); ++i)
      if (!isfinite(d[i])) c->fault = MA_CTRL_FAULT_NUMERIC;
  }
  msg->seq = b->seq;
  msg->arm = (uint16_t)b->arm;
  msg->flags = (uint16_t)(((unsigned)c->fault & MSG_FAULT_MASK) |
                          (c->saturated_last ? MSG_SATURATED : 0u));
  b->measured = 1;
  return c->fault == MA_CTRL_FAULT_NONE ? MA_CTRL_OK : MA_CTRL_FAULT;
}

/* ctrl_step's safe output from this arm alone: the gravity hold tau = L_i(theta_i, 0, 0) -
 * hold_damping dtheta_i, saturated, with the object's orientation this arm's R_bi (the
 * controller's parameters when trusted, else the model's defaults), or zero torque. */
static void board_safe_output(MA(board) *b, const MA(board_input) *in, MA(board_output) *out) {
  static const real zeros[MA_NU > MA_DIM(N_ARM_MAX) ? MA_NU : MA_DIM(N_ARM_MAX)] = {0};
  MA(controller) *c = &b->c;
  const int trusted = b->trusted, o = arm_offset[b->arm], n = arm_joints[b->arm];
  const real *payload = trusted ? c->payload : payload_default;
  const real hold = trusted ? c->hold_damping : DEFAULT_HOLD_DAMPING;
  real damping = trusted ? c->damping : DEFAULT_DAMPING;
  real obj[MA_DIM(NOBJECT)], n_r[6];
  int i, ok = b->state_ok;
  if (!trusted) {
    const real floor_ = MA(ctrl_damping_min)();
    if (damping < floor_) damping = floor_;
  }
  clear(out->tau_pm, MA_DIM(N_ARM_MAX));
  clear(out->tau_f, MA_DIM(N_ARM_MAX));
  clear(out->tau, MA_DIM(N_ARM_MAX));
  if (ok) {
    /* object terms [vec(R_b); w_a = 0; l_e = 0] (l_e meets only x_f = 0); the damped inverse
     * as in safe_output */
    clear(obj, MA_DIM(NOBJECT));
    arm_measure[b->arm](in->theta, zeros, zeros, NULL, obj, NULL, NULL, NULL, b->terms,
                        &c->work);
    MA(couple_control)(obj, zeros, zeros, payload, NULL, NULL, NULL, n_r, &c->work);
    arm_torque_dls[b->arm](b->terms, zeros, zeros, zeros, zeros, n_r, &damping, out->tau_pm,
                           NULL, &c->work);
    for (i = 0; i < n; ++i) {
      real t = out->tau_pm[i] - hold * in->dtheta[i];
      real lim = trusted ? c->tau_max[o + i]
                         : (tau_limit[o + i] < LIMIT_NONE ? tau_limit[o + i] : TAU_MAX_FALLBACK);
      if (!isfinite(t)) { ok = 0; break; }
      if (t > lim) t = lim;
      if (t < -lim) t = -lim;
      out->tau[i] = t;
    }
  }
  if (!ok) {
    clear(out->tau, MA_DIM(N_ARM_MAX));
    clear(out->tau_pm, MA_DIM(N_ARM_MAX));
    c->status |= MA_CTRL_ZERO;
  } else {
    c->status |= MA_CTRL_HOLD;
  }
}

int MA(board_step_torque)(MA(board) *b, const MA(board_input) *in,
                          const MA(msg_up) *const msgs[MA_R], MA(board_output) *out) {
  MA(controller) *c;
  real p_b[3 * MA_R], R_b[9 * MA_R], s_b[6 * MA_R], f_b[6 * MA_R], obj[MA_DIM(NOBJECT)];
  real x_p[MA_NU], x_f[MA_NU], integral_new[MA_NU], w_p[MA_NU], y_f[MA_NU], m_x[6], n_r[6];
  real sigma[MA_DIM(N_ARM_MAX)], dob_new[MA_DIM(N_ARM_MAX)];
  int i, k, arm, o, n, damped = 0, saturated = 0, saturated_any = 0, measured = 0;
  if (!b || !in || !msgs || !out) return MA_CTRL_ERR_NULL;
  c = &b->c;
  arm = b->arm;
  o = arm_offset[arm];
  n = arm_joints[arm];
  if (!b->measured && c->fault == MA_CTRL_FAULT_NONE) c->fault = MA_CTRL_FAULT_LINK;
  b->measured = 0;
  /* every board's message of this step, or a fault: latched here as on its sender */
  for (k = 0; k < MA_R && c->fault == MA_CTRL_FAULT_NONE; ++k) {
    const MA(msg_up) *m = msgs[k];
    if (!m || m->seq != b->seq || m->arm != (uint16_t)k) c->fault = MA_CTRL_FAULT_LINK;
    else if ((m->flags & MSG_FAULT_MASK) != 0u) c->fault = MA_CTRL_FAULT_PEER;
  }
  if (c->fault == MA_CTRL_FAULT_NONE) {
    for (k = 0; k < MA_R; ++k) {
      const real *d = msgs[k]->data;
      for (i = 0; i < 3; ++i) p_b[3 * k + i] = d[MA_DIM(MSG_P_B) + i];
      for (i = 0; i < 9; ++i) R_b[9 * k + i] = d[MA_DIM(MSG_R_B) + i];
      for (i = 0; i < 6; ++i) s_b[6 * k + i] = d[MA_DIM(MSG_S_B) + i];
      for (i = 0; i < 6; ++i) f_b[6 * k + i] = d[MA_DIM(MSG_F_B) + i];
      out->manipulability[k] = d[MA_DIM(MSG_W)];
      damped |= !(out->manipulability[k] >= c->manipulability_min);
      saturated_any |= (msgs[k]->flags & MSG_SATURATED) != 0u;
    }
    for (i = 0; i < 6; ++i) out->f_h[i] = b->f_h[i];
    /* the couple, as on every board: measurement, the law's object-space part, coupling */
    MA(couple)(p_b, R_b, s_b, f_b, in->du_d, c->payload, out->z_c, out->R_a, out->u_c,
               out->h_c, obj, &c->work);
    measured = 1;
    object_law(c, in->z_d, in->u_d, in->du_d, in->h_d, out->z_c, out->u_c, out->h_c, out->R_a,
               saturated_any, integral_new, x_p, x_f);
    MA(couple_control)(obj, x_p, x_f, c->payload, w_p, y_f, m_x, n_r, &c->work);
    /* this arm's torques */
    posture_sigma(c, o, n, in->theta, in->dtheta, sigma);
    if (damped) {
      arm_torque_dls[arm](b->terms, sigma, w_p + 6 * arm, y_f + 6 * arm, m_x, n_r, &c->damping,
                          out->tau_pm, out->tau_f, &c->work);
      c->status |= MA_CTRL_DAMPED;
    } else {
      arm_torque[arm](b->terms, sigma, w_p + 6 * arm, y_f + 6 * arm, m_x, n_r, out->tau_pm,
                      out->tau_f, &c->work);
    }
    if (!observe_arm(c, arm, b->terms, in->dtheta, dob_new)) {
      c->fault = MA_CTRL_FAULT_NUMERIC;
      for (i = 0; i < n; ++i) dob_new[i] = c->dob_estimate[o + i];
    }
    for (i = 0; i < n; ++i) out->tau_d[i] = c->dob_cutoff > C_(0.0) ? dob_new[i] : C_(0.0);
    if (c->fault == MA_CTRL_FAULT_NONE &&
        !saturate_torque(c->tau_max + o, n, out->tau_pm, out->tau_f, out->tau_d, out->tau,
                         &saturated))
      c->fault = MA_CTRL_FAULT_NUMERIC;
    if (c->fault == MA_CTRL_FAULT_NONE) {
      for (i = 0; i < MA_NU; ++i) c->integral[i] = integral_new[i];
      for (i = 0; i < 6; ++i) {
        c->f_h_filtered[6 * arm + i] = b->f_h[i];
        c->dob_f_prev[6 * arm + i] = in->f_h[i] - c->f_h_bias[6 * arm + i];
      }
      c->filter_primed = 1;
      commit_observer_joints(c, o, n, out->tau, dob_new, in->dtheta);
      if (c->dob_steps < MA_DOB_HISTORY) ++c->dob_steps;
      /* this board's saturation, sent with the next message (the others' anti-windup) */
      c->saturated_last = saturated;
      if (saturated) c->status |= MA_CTRL_SATURATED;
    }
  }
  if (c->fault != MA_CTRL_FAULT_NONE) {
    if (!measured) {
      clear(out->z_c, MA_NU);
      clear(out->u_c, MA_NU);
      clear(out->h_c, MA_NU);
      clear(out->R_a, 9);
      clear(out->f_h, 6);
      clear(out->manipulability, MA_R);
      clear(out->tau_d, MA_DIM(N_ARM_MAX));
    }
    board_safe_output(b, in, out);
  }
  b->seq += 1u;
  out->status = c->status;
  out->fault = c->fault;
  return c->fault == MA_CTRL_FAULT_NONE ? MA_CTRL_OK : MA_CTRL_FAULT;
}
