/* runtime_friction.c: joint friction, compensated at the reference joint velocity and
 * identified per joint from what the joints lose while they move, and cancelled by the joint
 * torque loop where link-side torque sensors measure it (multiarm_runtime.h, "Friction
 * compensation", "Friction identification" and "Joint torque sensing"). */
#include "runtime_internal.h"

int MA(rt_friction_nonzero)(const MA(ctrl_params) *p) {
  int i;
  for (i = 0; i < MA_N; ++i)
    if (p->fr_viscous[i] != C_(0.0) || p->fr_coulomb_pos[i] != C_(0.0) ||
        p->fr_coulomb_neg[i] != C_(0.0))
      return 1;
  return 0;
}

/* One joint's friction parameters within their ranges (viscous b, Coulomb c+ and c-, the
 * joint's torque limit). */
static int joint_friction_valid(real b, real cp, real cm, real tau_max) {
  if (!isfinite(b) || b < C_(0.0) || b > C_(MA_PARAM_MAX)) return 0;
  if (!isfinite(cp) || cp < C_(0.0) || cp > tau_max) return 0;
  return isfinite(cm) && cm <= C_(0.0) && cm >= -tau_max;
}

/* The parameters' friction (ctrl_validate; tau_max is valid here). */
int MA(rt_friction_valid)(const MA(ctrl_params) *p) {
  int i;
  if (!finite_positive(&p->fr_width, 1) || p->fr_width > C_(MA_PARAM_MAX)) return 0;
  for (i = 0; i < MA_N; ++i)
    if (!joint_friction_valid(p->fr_viscous[i], p->fr_coulomb_pos[i], p->fr_coulomb_neg[i],
                              p->tau_max[i]))
      return 0;
  return 1;
}

/* v = J^+ u_d (the damped inverse on a damped step) from this step's terms (the generated
 * velocity / velocity_dls: per arm, without forming J^+ or evaluating the kinematics again)
 * and tau_fr, the compensation at v. Returns 0 when a value is not finite. */
int MA(rt_friction_compensation)(MA(controller) *c, const real *u_d, int damped, real *v,
                                 real *tau_fr) {
  const MA(ctrl_params) *p = &c->active;
  const real w = p->fr_width;
  int i;
  MA(ctrl_scratch) *s = c->scratch;
  if (damped) MA(velocity_dls)(s->terms, u_d, &p->damping, v, &s->work);
  else MA(velocity)(s->terms, u_d, v, &s->work);
  for (i = 0; i < MA_N; ++i)
    if (!isfinite(v[i])) return 0;
  for (i = 0; i < MA_N; ++i) {
    const real vp = v[i] > C_(0.0) ? v[i] : C_(0.0), vm = v[i] < C_(0.0) ? v[i] : C_(0.0);
    tau_fr[i] = p->fr_viscous[i] * v[i] + p->fr_coulomb_pos[i] * M_(tanh)(vp / w) -
                p->fr_coulomb_neg[i] * M_(tanh)(vm / w);
  }
  return 1;
}

int MA(rt_friction_self_motion)(MA(controller) *c, const real *dtheta, const real *u_c,
                                int damped, real *v) {
#if MA_N > 6 * MA_R
  /* J^+ J dtheta through the law's u_c = J dtheta: what of the measured velocity the task
   * space holds; the rest is self-motion, which moves the joints (and their friction) without
   * moving any hand, so J^+ u_d cannot know it */
  const MA(ctrl_params) *p = &c->active;
  MA(ctrl_scratch) *s = c->scratch;
  real range[MA_N];
  int i;
  if (damped) MA(velocity_dls)(s->terms, u_c, &p->damping, range, &s->work);
  else MA(velocity)(s->terms, u_c, range, &s->work);
  for (i = 0; i < MA_N; ++i) {
    v[i] += dtheta[i] - range[i];
    if (!isfinite(v[i])) return 0;
  }
#else
  (void)c, (void)dtheta, (void)u_c, (void)damped, (void)v; /* no self-motion */
#endif
  return 1;
}

/* ---- the joint torque loop -------------------------------------------------------------------- */

int MA(rt_jts_on)(const MA(controller) *c) { return c->active.jts_gain > C_(0.0); }

/* The loop's new estimate and compensation (see the header): the residual loss of the interval
 * [t_{k-1}, t_k) from the held command (history entry dob_delay: the torque less both
 * compensations, plus the loop's own; the feedforward tau_fr it held is not counted), the
 * link-side torque tau_s and the rotor share at the differenced velocity; the estimate kept
 * until the history holds that interval's command. */
int MA(rt_jts_loop)(const MA(controller) *c, const real *tau_s, const real *dtheta,
                    real *estimate_new, real *tau_jts) {
  const MA(ctrl_params) *p = &c->active;
  const int d = MA(rt_sent_row)(c, p->dob_delay);
  const real b = c->jts_alpha;
  int i;
  for (i = 0; i < MA_N; ++i) {
    real f = c->jts_estimate[i];
    if (c->dob_steps > p->dob_delay) {
      const real a = (dtheta[i] - c->dob_dtheta_prev[i]) / p->dt;
      const real e = c->dob_tau_sent[d][i] + c->jts_sent[d][i] - tau_s[i] - p->jts_armature[i] * a;
      f += b * (e - f);
      if (f > p->tau_max[i]) f = p->tau_max[i];
      if (f < -p->tau_max[i]) f = -p->tau_max[i];
    }
    if (!isfinite(f)) return 0;
    estimate_new[i] = f;
    tau_jts[i] = p->jts_gain * f;
  }
  return 1;
}

/* ---- identification -------------------------------------------------------------------------- */

int MA(ctrl_friction_begin)(MA(controller) *c, MA(friction_sums) *sums, MA(real) speed_min) {
  int i, k;
  if (!c || !sums) return MA_CTRL_ERR_NULL;
  if (!isfinite(speed_min) || speed_min < C_(0.0)) return MA_CTRL_ERR_FRICTION;
  for (i = 0; i < MA_N; ++i) {
    for (k = 0; k < 6; ++k) sums->ata[i][k] = C_(0.0);
    for (k = 0; k < 3; ++k) sums->atb[i][k] = C_(0.0);
    sums->yty[i] = C_(0.0);
    sums->pos[i] = sums->neg[i] = 0;
    sums->vmax[i] = C_(0.0);
    sums->win_phi[i][0] = sums->win_phi[i][1] = sums->win_y[i] = C_(0.0);
  }
  sums->speed_min = speed_min;
  sums->win_count = 0;
  {
    /* the window in samples of the committed dt (valid, > 0, when committed; 1 otherwise) */
    const real w = c->active.dt > C_(0.0) ? C_(MA_FRICTION_WINDOW) / c->active.dt : C_(1.0);
    sums->win_len = w < C_(1.5) ? 1 : (w > C_(1000.0) ? 1000 : (int)(w + C_(0.5)));
  }
  c->fid = sums;
  return MA_CTRL_OK;
}

/* One window's means (phi = [v, tanh(v / fr_width), 1], y) into joint i's running means, when
 * |v| >= speed_min. */
static void add_window(MA(friction_sums) *f, int i, real v, real s, real y) {
  const real phi[3] = {v, s, C_(1.0)};
  real k, *a = f->ata[i];
  int n;
  if (v >= f->speed_min && f->pos[i] < 0x3fffffff) ++f->pos[i];
  else if (v <= -f->speed_min && f->neg[i] < 0x3fffffff) ++f->neg[i];
  else return;
  if (M_(fabs)(v) > f->vmax[i]) f->vmax[i] = M_(fabs)(v);
  n = f->pos[i] + f->neg[i];
  k = (real)n; /* running means: no growing sum to lose precision in float */
  a[0] += (phi[0] * phi[0] - a[0]) / k;
  a[1] += (phi[0] * phi[1] - a[1]) / k;
  a[2] += (phi[0] - a[2]) / k;
  a[3] += (phi[1] * phi[1] - a[3]) / k;
  a[4] += (phi[1] - a[4]) / k;
  a[5] += (C_(1.0) - a[5]) / k;
  f->atb[i][0] += (phi[0] * y - f->atb[i][0]) / k;
  f->atb[i][1] += (phi[1] * y - f->atb[i][1]) / k;
  f->atb[i][2] += (y - f->atb[i][2]) / k;
  f->yty[i] += (y * y - f->yty[i]) / k;
}

int MA(ctrl_friction_add)(MA(controller) *c, const MA(real) v[MA_N],
                          const MA(real) tau_friction[MA_N]) {
  MA(friction_sums) *f;
  int i;
  if (!c || !v || !tau_friction) return MA_CTRL_ERR_NULL;
  f = c->fid;
  if (!f || !finite_positive(&c->active.fr_width, 1)) return MA_CTRL_ERR_FRICTION;
  for (i = 0; i < MA_N; ++i)
    if (!isfinite(v[i]) || !isfinite(tau_friction[i])) return MA_CTRL_ERR_FRICTION;
  for (i = 0; i < MA_N; ++i) {
    f->win_phi[i][0] += v[i];
    f->win_phi[i][1] += M_(tanh)(v[i] / c->active.fr_width);
    f->win_y[i] += tau_friction[i];
  }
  if (++f->win_count < f->win_len) return MA_CTRL_OK;
  for (i = 0; i < MA_N; ++i) {
    const real k = (real)f->win_count;
    add_window(f, i, f->win_phi[i][0] / k, f->win_phi[i][1] / k, f->win_y[i] / k);
    f->win_phi[i][0] = f->win_phi[i][1] = f->win_y[i] = C_(0.0);
  }
  f->win_count = 0;
  return MA_CTRL_OK;
}

/* Joint i's fit: x = (b, c, d) from the running means (columns scaled to unit diagonal before
 * the eigen-decomposition), its standard errors, residual and condition into est. 0 when the
 * joint is refused. */
static int fit_joint(const MA(friction_sums) *f, int i, MA(friction_estimate) *est, real x[3]) {
  const real *m = f->ata[i], *g = f->atb[i];
  const int n = f->pos[i] + f->neg[i];
  real a[9], v[9], lam[3], d[3], inv[9], lmax = C_(0.0), lmin, res, s2;
  int p, q, k;
  est->samples_pos[i] = f->pos[i];
  est->samples_neg[i] = f->neg[i];
  est->condition[i] = (real)INFINITY;
  if (f->pos[i] < MA_FRICTION_SAMPLES_MIN || f->neg[i] < MA_FRICTION_SAMPLES_MIN)
    return 0;
  a[0] = m[0]; a[1] = a[3] = m[1]; a[2] = a[6] = m[2];
  a[4] = m[3]; a[5] = a[7] = m[4]; a[8] = m[5];
  for (p = 0; p < 3; ++p) {
    d[p] = M_(sqrt)(a[4 * p]);
    if (!(d[p] > C_(0.0))) return 0;
  }
  for (p = 0; p < 3; ++p)
    for (q = 0; q < 3; ++q) a[p + 3 * q] /= d[p] * d[q];
  MA(rt_sym_eig)(a, v, lam, 3);
  for (p = 0; p < 3; ++p) if (lam[p] > lmax) lmax = lam[p];
  lmin = lmax;
  for (p = 0; p < 3; ++p) if (lam[p] < lmin) lmin = lam[p];
  if (!(lmin > C_(0.0))) return 0;
  est->condition[i] = lmax / lmin;
  if (!(est->condition[i] <= C_(MA_FRICTION_COND_MAX))) return 0;
  /* inverse of the mean normal matrix: D^-1 V Lambda^-1 V^T D^-1 */
  for (p = 0; p < 3; ++p)
    for (q = 0; q < 3; ++q) {
      real acc = C_(0.0);
      for (k = 0; k < 3; ++k) acc += v[p + 3 * k] * v[q + 3 * k] / lam[k];
      inv[p + 3 * q] = acc / (d[p] * d[q]);
    }
  for (p = 0; p < 3; ++p) {
    real acc = C_(0.0);
    for (q = 0; q < 3; ++q) acc += inv[p + 3 * q] * g[q];
    x[p] = acc;
  }
  /* mean squared residual |y|^2 - 2 x^T A^T y + x^T A^T A x (means), unbiased over n - 3 */
  res = f->yty[i] - C_(2.0) * (x[0] * g[0] + x[1] * g[1] + x[2] * g[2]);
  res += x[0] * (m[0] * x[0] + m[1] * x[1] + m[2] * x[2]);
  res += x[1] * (m[1] * x[0] + m[3] * x[1] + m[4] * x[2]);
  res += x[2] * (m[2] * x[0] + m[4] * x[1] + m[5] * x[2]);
  if (res < C_(0.0)) res = C_(0.0);
  est->residual[i] = M_(sqrt)(res);
  s2 = res * (real)n / (real)(n - 3);
  est->std_viscous[i] = M_(sqrt)(s2 * inv[0] / (real)n);
  est->std_coulomb[i] = M_(sqrt)(s2 * inv[4] / (real)n);
  est->offset[i] = x[2];
  for (p = 0; p < 3; ++p) if (!isfinite(x[p])) return 0;
  if (!isfinite(est->std_viscous[i]) || !isfinite(est->std_coulomb[i])) return 0;
  /* negative friction: zero within the noise, refused beyond it */
  if (x[0] < -C_(MA_FRICTION_SIGMA) * est->std_viscous[i]) return 0;
  if (x[1] < -C_(MA_FRICTION_SIGMA) * est->std_coulomb[i]) return 0;
  if (x[0] < C_(0.0)) x[0] = C_(0.0);
  if (x[1] < C_(0.0)) x[1] = C_(0.0);
  return 1;
}

int MA(ctrl_friction_end)(MA(controller) *c, MA(friction_estimate) *estimate) {
  MA(friction_estimate) est;
  MA(ctrl_params) *p;
  const MA(friction_sums) *f;
  int i, ok, in_range = 1;
  if (!c) return MA_CTRL_ERR_NULL;
  p = &c->active;
  f = c->fid;
  c->fid = NULL;
  est.joint = -1;
  for (i = 0; i < MA_N; ++i) {
    est.viscous[i] = est.coulomb_pos[i] = est.coulomb_neg[i] = est.offset[i] = C_(0.0);
    est.std_viscous[i] = est.std_coulomb[i] = est.residual[i] = (real)INFINITY;
    est.condition[i] = (real)INFINITY;
    est.samples_pos[i] = est.samples_neg[i] = 0;
    est.accepted[i] = est.kept[i] = 0;
  }
  ok = f != NULL;
  for (i = 0; i < MA_N && f; ++i) {
    real x[3], span, asym;
    int joint_ok = fit_joint(f, i, &est, x);
    if (joint_ok) {
      /* the prior's asymmetry (not identifiable from the data, see the header) */
      span = p->fr_coulomb_pos[i] - p->fr_coulomb_neg[i];
      asym = span > C_(0.0) ? (p->fr_coulomb_pos[i] + p->fr_coulomb_neg[i]) / span : C_(0.0);
      est.viscous[i] = x[0];
      est.coulomb_pos[i] = x[1] * (C_(1.0) + asym);
      est.coulomb_neg[i] = -x[1] * (C_(1.0) - asym);
      joint_ok = est.coulomb_pos[i] + x[0] * f->vmax[i] <= p->tau_max[i] &&
                 -est.coulomb_neg[i] + x[0] * f->vmax[i] <= p->tau_max[i];
    }
    est.accepted[i] = joint_ok;
    /* the data must show the prior wrong before it is replaced: a fit within MA_FRICTION_SIGMA
     * standard errors of the prior in both b and c keeps it (what a friction-free joint's fit
     * takes from the model's error, not from friction) */
    est.kept[i] = joint_ok &&
                  !(M_(fabs)(x[0] - p->fr_viscous[i]) >
                        C_(MA_FRICTION_SIGMA) * est.std_viscous[i] ||
                    M_(fabs)(x[1] - C_(0.5) * (p->fr_coulomb_pos[i] - p->fr_coulomb_neg[i])) >
                        C_(MA_FRICTION_SIGMA) * est.std_coulomb[i]);
    if (!joint_ok && est.joint < 0) est.joint = i;
    ok = ok && joint_ok;
  }
  if (estimate) *estimate = est;
  if (!ok) return MA_CTRL_ERR_FRICTION;
  /* into the committed copy; an estimate outside ctrl_validate's ranges (a
   * viscous b above MA_PARAM_MAX) leaves the controller uncommitted, as a refused commit */
  for (i = 0; i < MA_N; ++i) {
    if (est.kept[i]) continue; /* the prior stays: in range, as committed */
    p->fr_viscous[i] = est.viscous[i];
    p->fr_coulomb_pos[i] = est.coulomb_pos[i];
    p->fr_coulomb_neg[i] = est.coulomb_neg[i];
    in_range = in_range && joint_friction_valid(est.viscous[i], est.coulomb_pos[i],
                                                est.coulomb_neg[i], p->tau_max[i]);
  }
  c->friction_on = MA(rt_friction_nonzero)(p);
  if (!in_range) c->committed = 0u;
  return MA_CTRL_OK;
}
