/* runtime_estimation.c: what the controller measures about its own setup at rest: the wrist
 * sensors' bias (tare) and the payload's mass and centre of mass (payload identification). */
#include "runtime_internal.h"

static const real gravity[3] = MA_DIM(GRAVITY);

/* ---- tare ------------------------------------------------------------------------------------ */

int MA(ctrl_tare_begin)(MA(controller) *c, MA(tare_sums) *sums) {
  int i;
  if (!c || !sums) return MA_CTRL_ERR_NULL;
  for (i = 0; i < MA_NU; ++i) sums->mean[i] = C_(0.0);
  sums->count = 0;
  c->tare = sums;
  return MA_CTRL_OK;
}

int MA(ctrl_tare_add)(MA(controller) *c, const real f_h_raw[MA_NU],
                      const real f_h_expected[MA_NU]) {
  static const real zeros[MA_NU] = {0};
  const real *e = f_h_expected ? f_h_expected : zeros;
  const MA(ctrl_params) *p;
  MA(tare_sums) *t;
  real k;
  int i;
  if (!c || !f_h_raw) return MA_CTRL_ERR_NULL;
  p = &c->active;
  t = c->tare;
  if (!t || t->count >= 0x7fffffff) return MA_CTRL_ERR_TARE;
  if (!all_finite(f_h_raw, MA_NU, p->f_max) || !all_finite(e, MA_NU, p->f_max))
    return MA_CTRL_ERR_TARE;
  /* running mean (no growing sum to lose precision in float) */
  t->count += 1;
  k = (real)t->count;
  for (i = 0; i < MA_NU; ++i) t->mean[i] += ((f_h_raw[i] - e[i]) - t->mean[i]) / k;
  return MA_CTRL_OK;
}

int MA(ctrl_tare_end)(MA(controller) *c) {
  MA(ctrl_params) *p;
  const MA(tare_sums) *t;
  int i;
  if (!c) return MA_CTRL_ERR_NULL;
  p = &c->active;
  t = c->tare;
  c->tare = NULL;
  if (!t || t->count <= 0) return MA_CTRL_ERR_TARE;
  if (!all_finite(t->mean, MA_NU, p->f_max)) return MA_CTRL_ERR_BIAS;
  for (i = 0; i < MA_NU; ++i) p->f_h_bias[i] = t->mean[i];
  c->filter_primed = 0;
  return MA_CTRL_OK;
}

/* ---- payload identification ----------------------------------------------------------------- */

int MA(ctrl_payload_begin)(MA(controller) *c, MA(payload_sums) *sums) {
  int i;
  if (!c || !sums) return MA_CTRL_ERR_NULL;
  for (i = 0; i < 16; ++i) sums->ata[i] = C_(0.0);
  for (i = 0; i < 4; ++i) sums->atb[i] = C_(0.0);
  sums->btb[0] = sums->btb[1] = C_(0.0);
  sums->count = 0;
  c->ident = sums;
  return MA_CTRL_OK;
}

/* One sample at rest: b = f_a (world, at O_a) from f_h - f_h_bias through the sensor map, R_a
 * from z; A = [-g 0; 0 [g]x R_a] (6 x 4, unknowns x = (m, m c)); running means of A^T A,
 * A^T b and |b|^2 (force and moment rows apart). */
int MA(ctrl_payload_add)(MA(controller) *c, const real theta[MA_N], const real f_h[MA_NU]) {
  static const real zeros[MA_N > 6 ? MA_N : 6] = {0};
  const MA(ctrl_params) *p;
  MA(payload_sums) *s;
  real f_corr[MA_NU], f_a[6], R_a[9], a[24], ata[16], atb[4], k;
  int i, j, m;
  if (!c || !theta || !f_h || !c->scratch) return MA_CTRL_ERR_NULL;
  p = &c->active;
  s = c->ident;
  if (!s || s->count >= 0x7fffffff) return MA_CTRL_ERR_IDENT;
  for (i = 0; i < MA_N; ++i)
    if (!isfinite(theta[i]) || theta[i] < p->q_min[i] || theta[i] > p->q_max[i])
      return MA_CTRL_ERR_IDENT;
  if (!all_finite(f_h, MA_NU, p->f_max)) return MA_CTRL_ERR_IDENT;
  for (i = 0; i < MA_NU; ++i) f_corr[i] = f_h[i] - p->f_h_bias[i];
  /* f_a does not depend on the payload given to the sensor map (only h does) */
  MA(sensor)(theta, zeros, f_corr, zeros, p->payload, NULL, f_a, &c->scratch->work);
  MA(z)(theta, NULL, R_a, NULL, &c->scratch->work);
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
  s->count += 1;
  k = (real)s->count;
  for (i = 0; i < 16; ++i) s->ata[i] += (ata[i] - s->ata[i]) / k;
  for (i = 0; i < 4; ++i) s->atb[i] += (atb[i] - s->atb[i]) / k;
  s->btb[0] += ((f_a[0] * f_a[0] + f_a[1] * f_a[1] + f_a[2] * f_a[2]) - s->btb[0]) / k;
  s->btb[1] += ((f_a[3] * f_a[3] + f_a[4] * f_a[4] + f_a[5] * f_a[5]) - s->btb[1]) / k;
  return MA_CTRL_OK;
}

#define RANK_TOL C_(1e-9) /* eigenvalues below RANK_TOL * lambda_max count as zero */

int MA(ctrl_payload_end)(MA(controller) *c, MA(payload_estimate) *estimate) {
  MA(ctrl_params) *p;
  real a[16], v[16], lam[4], x[4], lmax = C_(0.0), lmin, res_f, res_m, p_new[MA_NPAYLOAD], ratio;
  int i, j, n, rank = 0;
  const MA(payload_sums) *s;
  MA(payload_estimate) est;
  if (!c) return MA_CTRL_ERR_NULL;
  p = &c->active;
  s = c->ident;
  n = s ? s->count : 0;
  c->ident = NULL;
  est.mass = C_(0.0);
  for (i = 0; i < 3; ++i) est.com[i] = C_(0.0);
  est.condition = (real)INFINITY;
  est.rank = 0;
  est.samples = n;
  est.residual_force = est.residual_moment = C_(0.0);
  if (n <= 0) {
    if (estimate) *estimate = est;
    return MA_CTRL_ERR_IDENT;
  }
  for (i = 0; i < 16; ++i) a[i] = s->ata[i];
  MA(rt_sym_eig)(a, v, lam, 4);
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
    for (i = 0; i < 4; ++i) proj += v[i + 4 * j] * s->atb[i];
    for (i = 0; i < 4; ++i) x[i] += proj / lam[j] * v[i + 4 * j];
  }
  /* the mass alone: the force rows, -g m = F (the blocks of A^T A decouple) */
  est.mass = s->ata[0] > C_(0.0) ? s->atb[0] / s->ata[0] : C_(0.0);
  /* mean squared residuals: |b|^2 - 2 x^T A^T b + x^T A^T A x, force and moment blocks */
  res_f = s->btb[0] - C_(2.0) * x[0] * s->atb[0] + x[0] * x[0] * s->ata[0];
  res_m = s->btb[1];
  for (i = 1; i < 4; ++i) {
    res_m -= C_(2.0) * x[i] * s->atb[i];
    for (j = 1; j < 4; ++j) res_m += x[i] * s->ata[i + 4 * j] * x[j];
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
  ratio = x[0] / p->payload[0];
  p_new[0] = x[0];
  for (i = 0; i < 3; ++i) p_new[i + 1] = est.com[i];
  for (i = 4; i < MA_NPAYLOAD; ++i) p_new[i] = p->payload[i] * ratio;
  if (!isfinite(ratio) || !MA(ctrl_payload_valid)(p_new)) return MA_CTRL_ERR_PAYLOAD;
  for (i = 0; i < MA_NPAYLOAD; ++i) p->payload[i] = p_new[i];
  return MA_CTRL_OK;
}
