/* runtime_law.c: the hybrid control law (7) around a generated model and the step: the wrist
 * wrench filter, the checks of the state, the law's object-space part, saturation, the safe
 * output and ctrl_step. */
#include "runtime_internal.h"

/* ---- the pieces (shared with the board split) ------------------------------------------------ */

/* The wrench the sensor map uses: x = raw - bias, then the first-order low-pass per component,
 * y = y_prev + a (x - y_prev), a = 1 - exp(-2 pi f_c dt) (y = x when unprimed or f_c = 0), for
 * the count components from first (f_raw and y hold those only). Writes y; the controller's
 * filter state is committed by the caller. Returns 0 when a value is not finite. */
int MA(rt_filter_wrench)(const MA(controller) *c, int first, int count, const real *f_raw,
                         real *y) {
  const MA(ctrl_params) *p = &c->active;
  int j;
  for (j = 0; j < count; ++j) {
    const int i = first + j;
    real x = f_raw[j] - p->f_h_bias[i];
    real fc = p->f_h_cutoff[i];
    if (!c->filter_primed || fc == C_(0.0)) {
      y[j] = x;
    } else {
      real a = c->f_h_alpha[i];
      real prev = c->f_h_filtered[i];
      y[j] = prev + a * (x - prev);
    }
    if (!isfinite(y[j])) return 0;
  }
  return 1;
}

/* tau = sat(tau_pm + tau_f + tau_fr - tau_d) for n joints with limits tau_max (*saturated set
 * when one is clipped). 0 at the first sum that is not finite (tau written up to it). */
int MA(rt_saturate_torque)(const real *tau_max, int n, const real *tau_pm, const real *tau_f,
                           const real *tau_fr, const real *tau_d, real *tau, int *saturated) {
  int i;
  for (i = 0; i < n; ++i) {
    real t = tau_pm[i] + tau_f[i] + tau_fr[i] - tau_d[i];
    if (!isfinite(t)) return 0;
    if (t > tau_max[i]) { t = tau_max[i]; *saturated = 1; }
    if (t < -tau_max[i]) { t = -tau_max[i]; *saturated = 1; }
    tau[i] = t;
  }
  return 1;
}

/* theta within [q_min, q_max] and |dtheta| <= qd_max, all finite, for the count joints from
 * first (theta and dtheta hold those only); with trusted = 0 against the model's joint limits
 * and the default speed limit instead of the controller's. */
int MA(rt_state_usable)(const MA(controller) *c, int first, int count, const real *theta,
                        const real *dtheta, int trusted) {
  const MA(ctrl_params) *p = &c->active;
  int j;
  if (trusted) {
    /* every step: the limits' rows chosen once, not per joint; the committed limits are
     * finite (ctrl_validate), so a NaN or an infinity fails these comparisons by itself */
    const real *lo = p->q_min + first, *hi = p->q_max + first, *qd = p->qd_max + first;
    for (j = 0; j < count; ++j)
      if (!(theta[j] >= lo[j] && theta[j] <= hi[j] && M_(fabs)(dtheta[j]) <= qd[j])) return 0;
    return 1;
  }
  for (j = 0; j < count; ++j) {
    const int i = first + j;
    if (!isfinite(theta[j]) || theta[j] < MA(rt_q_lower)[i] || theta[j] > MA(rt_q_upper)[i])
      return 0;
    if (!isfinite(dtheta[j]) || M_(fabs)(dtheta[j]) > default_qd_max(i)) return 0;
  }
  return 1;
}

/* One 3-block of Psi x, y = R diag(s) R^T x. Where the block does not depend on R (s all 0 or
 * all 1: y = 0 or y = x, the defaults' internal and rotation blocks) or R is exactly the
 * identity (the default contact frame), the selection by index, y_i = s_i x_i; else the
 * rotations (rt_select3). */
static void select_block(const real *R, int identity, const int *s, const real *x, real *y) {
  int i;
  if (identity || (s[0] == s[1] && s[1] == s[2])) {
    for (i = 0; i < 3; ++i) y[i] = s[i] ? x[i] : C_(0.0);
  } else {
    MA(rt_select3)(R, s, x, y);
  }
}

/* R == I exactly (column-major 3 x 3). */
static int is_identity(const real *R) {
  int i;
  for (i = 0; i < 9; ++i)
    if (R[i] != (i % 4 == 0 ? C_(1.0) : C_(0.0))) return 0;
  return 1;
}

/* Psi x (position part) into xp and Psi_bar x into xf, block by block
 * (docs/model.md#selection-matrices). */
static void apply_psi(const MA(controller) *c, const real *R_a, const real *x, real *psi_x) {
  const MA(ctrl_params) *p = &c->active;
  const int e_identity = is_identity(p->R_e);
  int k;
  select_block(p->R_e, e_identity, p->s_e, x, psi_x);
  select_block(p->R_e, e_identity, p->s_e + 3, x + 3, psi_x + 3);
  for (k = 0; k < 2 * (MA_R - 1); ++k)
    select_block(R_a, 0, p->s_i + 3 * k, x + 6 + 3 * k, psi_x + 6 + 3 * k);
}

/* One integral's update: v = clamp(state + dt e, +-limit), frozen (v = state) while the last
 * output saturated; sets the status flags. */
static void integrate(MA(controller) *c, const real *state, const real *e, const real *limit,
                      int frozen, real *v) {
  const real dt = c->active.dt;
  int i;
  for (i = 0; i < MA_NU; ++i) {
    real w = state[i];
    if (!frozen) w += e[i] * dt;
    if (w > limit[i]) { w = limit[i]; c->status |= MA_CTRL_INTEGRAL_CLAMPED; }
    if (w < -limit[i]) { w = -limit[i]; c->status |= MA_CTRL_INTEGRAL_CLAMPED; }
    v[i] = w;
  }
}

/* The law's object-space part (equation 7, between the measurement and the torques): the
 * errors (rotation-error vectors, B_a = I), the force integral (clamped, frozen while the
 * output saturated: anti-windup) into integral_new, the pose integral of Psi e_z (the same;
 * only when on: off, z_integral_new is not written and the caller keeps the state) into
 * z_integral_new, x_p = Psi [K_p e_z + K_d e_u + K_iz I_z + du_d] (ff_force_dirs: the
 * same with du_d outside Psi) and x_f = Psi_bar [K_f e_h + K_i int + K_v e_u + h_d]. Sets the
 * integrals' status flags. */
void MA(rt_object_law)(MA(controller) *c, const real *z_d, const real *u_d, const real *du_d,
                       const real *h_d, const real *z_c, const real *u_c, const real *h_c,
                       const real *R_a, int saturated_last, real *integral_new,
                       real *z_integral_new, real *x_p, real *x_f) {
  const MA(ctrl_params) *p = &c->active;
  real e_z[MA_NU], e_u[MA_NU], e_h[MA_NU], x[MA_NU];
  int i, k;
  for (k = 0; k < MA_R; ++k) {
    for (i = 0; i < 3; ++i) e_z[6 * k + i] = z_d[6 * k + i] - z_c[6 * k + i];
    /* the object's rotation is R_a itself (block 0), the others' from their coordinates */
    MA(rt_rotation_error)(z_d + 6 * k + 3, z_c + 6 * k + 3, k == 0 ? R_a : NULL,
                          e_z + 6 * k + 3);
  }
  /* e_u against the reference delayed as the measured velocity is (u_lag 0: the paper's) */
  for (i = 0; i < MA_NU; ++i) {
    e_u[i] = u_d[i] - p->u_lag * du_d[i] - u_c[i];
    e_h[i] = h_d[i] - h_c[i];
  }
  integrate(c, c->integral, e_h, p->integral_max, saturated_last, integral_new);
  if (saturated_last) c->status |= MA_CTRL_INTEGRAL_FROZEN;
  /* off, du_d inside Psi as the paper writes it (the same bits as before the option) */
  for (i = 0; i < MA_NU; ++i)
    x[i] = p->kp[i] * e_z[i] + p->kd[i] * e_u[i] + (p->ff_force_dirs ? C_(0.0) : du_d[i]);
  if (c->z_integral_on) {
    /* Psi is linear: Psi (x + K_iz I_z) with I_z already selected (K_iz diagonal per 3-block
     * with equal entries keeps it so, and Psi Psi = Psi) */
    real psi_e[MA_NU];
    apply_psi(c, R_a, e_z, psi_e);
    integrate(c, c->z_integral, psi_e, p->z_integral_max, saturated_last, z_integral_new);
    for (i = 0; i < MA_NU; ++i) x[i] += p->ki_z[i] * z_integral_new[i];
  }
  apply_psi(c, R_a, x, x_p);
  if (p->ff_force_dirs)
    for (i = 0; i < MA_NU; ++i) x_p[i] += du_d[i]; /* Psi du_d + Psi_bar du_d */
  for (i = 0; i < MA_NU; ++i)
    x[i] = p->kf[i] * e_h[i] + p->ki[i] * integral_new[i] + p->kv[i] * e_u[i] + h_d[i];
  apply_psi(c, R_a, x, x_f);
  for (i = 0; i < MA_NU; ++i) x_f[i] = x[i] - x_f[i];
}

/* ---- the step -------------------------------------------------------------------------------- */

/* The safe output. With a usable state: gravity hold, tau = L(theta, 0, 0) (arm gravity and
 * the object's weight shared through the closed chain; no friction compensation: the joints'
 * friction helps to hold) - hold_damping * dtheta, saturated at
 * MA_HOLD_TORQUE_FRACTION of the torque limits.
 * Otherwise zero torque. Never non-finite. trusted = 0 (the parameters fail ctrl_validate):
 * the hold uses the model's own defaults (description payload and torque limits, default
 * damping), none of the controller's parameters. */
static void safe_output(MA(controller) *c, const MA(ctrl_input) *in, int state_ok, int trusted,
                        MA(ctrl_output) *out) {
  const MA(ctrl_params) *p = &c->active;
  MA(ctrl_scratch) *s = c->scratch;
  static const real zeros[MA_NU > MA_N ? MA_NU : MA_N] = {0};
  const real *payload = trusted ? p->payload : MA(rt_payload_default);
  const real hold = trusted ? p->hold_damping : DEFAULT_HOLD_DAMPING;
  real damping = trusted ? p->damping : DEFAULT_DAMPING;
  int i, ok = state_ok;
  if (!trusted) {
    const real floor_ = MA(ctrl_damping_min)();
    if (damping < floor_) damping = floor_;
  }
  clear(out->tau_pm, MA_N);
  clear(out->tau_f, MA_N);
  clear(out->tau_fr, MA_N);
  if (ok) {
    /* The damped inverse: at dtheta = 0 and sigma = 0 the inverse only meets zero vectors, so
     * L is the same, but it stays finite at an exactly singular J, where the exact inverse
     * gives 0 * Inf = NaN (and so zero torque instead of the hold). */
    MA(measure)(in->theta, zeros, zeros, zeros, payload, NULL, NULL, NULL, NULL, NULL,
                s->terms, &s->work);
    MA(control_dls)(s->terms, zeros, zeros, zeros, &damping, payload, out->tau_pm, NULL,
                    &s->work);
    for (i = 0; i < MA_N; ++i) {
      real t = out->tau_pm[i] - hold * in->dtheta[i];
      real lim = hold_limit(c, i, trusted);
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

int MA(ctrl_step)(MA(controller) *c, const MA(ctrl_input) *in, MA(ctrl_output) *out) {
  static const int offset[MA_R] = MA_DIM(ARM_OFFSETS);
  static const int nterms[MA_R] = MA_DIM(ARM_NTERMS);
  real sigma[MA_N], v_d[MA_N], raw[MA_N], y[MA_N], sum[MA_N], jts_new[MA_N];
  const real *comp; /* the compensations applied: tau_fr (+ tau_jts when that loop is on) */
  real x_p[MA_NU], x_f[MA_NU];
  real integral_new[MA_NU], z_integral_new[MA_NU], dob_new[MA_N];
  const MA(ctrl_params) *p;
  MA(ctrl_scratch) *s;
  int i, k, t, state_ok, trusted, damped = 0, saturated = 0, measured = 0, raw_all = 1, jts = 0;
  if (!c || !in || !out) return MA_CTRL_ERR_NULL;
  p = &c->active; /* the committed parameters */
  s = c->scratch;
  c->status = 0u;
  /* parameters never committed, or refused by the last commit, never reach the law; without a
   * scratch (a controller never initialised) nothing is computed: zero torque */
  trusted = c->committed == MA_CTRL_COMMITTED && s;
  state_ok = s && MA(rt_state_usable)(c, 0, MA_N, in->theta, in->dtheta, trusted);
  jts = trusted && MA(rt_jts_on)(c); /* off: in->tau_s is never read */
  if (c->fault == MA_CTRL_FAULT_NONE) {
    if (!trusted) c->fault = MA_CTRL_FAULT_PARAMS;
    else if (!state_ok) c->fault = MA_CTRL_FAULT_STATE;
    else if (!all_finite(in->f_h, MA_NU, p->f_max)) c->fault = MA_CTRL_FAULT_SENSOR;
    else if (jts && !all_finite(in->tau_s, MA_N, p->f_max)) c->fault = MA_CTRL_FAULT_SENSOR;
    else if (!all_finite(in->z_d, MA_NU, p->ref_max) || !all_finite(in->u_d, MA_NU, p->ref_max) ||
             !all_finite(in->du_d, MA_NU, p->ref_max) || !all_finite(in->h_d, MA_NU, p->ref_max))
      c->fault = MA_CTRL_FAULT_REFERENCE;
  }
  /* the wrist wrenches: raw - bias, low-pass filtered (the state is committed at the end) */
  if (c->fault == MA_CTRL_FAULT_NONE && !MA(rt_filter_wrench)(c, 0, MA_NU, in->f_h, out->f_h))
    c->fault = MA_CTRL_FAULT_SENSOR;
  if (c->fault == MA_CTRL_FAULT_NONE) {
    /* measured z, R_a, u, h, manipulability (the sensor map uses the desired acceleration) */
    MA(measure)(in->theta, in->dtheta, out->f_h, in->du_d, p->payload, out->z_c, out->R_a,
                out->u_c, out->h_c, out->manipulability, s->terms, &s->work);
    measured = 1;
    for (i = 0; i < MA_R; ++i) damped |= !(out->manipulability[i] >= p->manipulability_min);
    MA(rt_object_law)(c, in->z_d, in->u_d, in->du_d, in->h_d, out->z_c, out->u_c, out->h_c,
                      out->R_a, c->saturated_last, integral_new, z_integral_new, x_p, x_f);
    MA(rt_posture_sigma)(c, 0, MA_N, in->theta, in->dtheta, sigma);
    if (damped) {
      MA(control_dls)(s->terms, sigma, x_p, x_f, &p->damping, p->payload, out->tau_pm,
                      out->tau_f, &s->work);
      c->status |= MA_CTRL_DAMPED;
    } else {
      MA(control)(s->terms, sigma, x_p, x_f, p->payload, out->tau_pm, out->tau_f, &s->work);
    }
    /* friction compensation at the reference joint velocity (also the identification's
     * regressor) */
    clear(v_d, MA_N);
    clear(out->tau_fr, MA_N);
    if ((MA(rt_friction_on)(c) || c->fid) &&
        !MA(rt_friction_compensation)(c, in->u_d, damped, v_d, out->tau_fr))
      c->fault = MA_CTRL_FAULT_NUMERIC;
    /* while an identification runs, v_d (the compensation above has used it) becomes its
     * regressor */
    if (c->fid && c->fault == MA_CTRL_FAULT_NONE &&
        !MA(rt_friction_self_motion)(c, in->dtheta, out->u_c, damped, v_d))
      c->fault = MA_CTRL_FAULT_NUMERIC;
    /* the joint torque loop: the residual loss the link-side sensors measured, cancelled */
    clear(out->tau_jts, MA_N);
    comp = out->tau_fr;
    if (jts && c->fault == MA_CTRL_FAULT_NONE) {
      if (!MA(rt_jts_loop)(c, in->tau_s, in->dtheta, jts_new, out->tau_jts))
        c->fault = MA_CTRL_FAULT_NUMERIC;
      for (i = 0; i < MA_N; ++i) sum[i] = out->tau_fr[i] + out->tau_jts[i];
      comp = sum;
    }
    /* the disturbance observer: estimate from the previous interval, then compensate (no
     * arm's estimate moves when one is not finite) */
    for (k = 0, t = 0; k < MA_R && c->fault == MA_CTRL_FAULT_NONE; t += nterms[k], ++k) {
      const int o = offset[k];
      const int rc = MA(rt_observe_arm)(c, k, s->terms + t, in->dtheta + o, dob_new + o, raw + o);
      if (!rc) c->fault = MA_CTRL_FAULT_NUMERIC;
      raw_all = raw_all && rc == 2;
    }
    if (c->fault != MA_CTRL_FAULT_NONE)
      for (i = 0; i < MA_N; ++i) dob_new[i] = c->dob_estimate[i];
    for (i = 0; i < MA_N; ++i) out->tau_d[i] = p->dob_cutoff > C_(0.0) ? dob_new[i] : C_(0.0);
    if (c->fault == MA_CTRL_FAULT_NONE &&
        !MA(rt_saturate_torque)(p->tau_max, MA_N, out->tau_pm, out->tau_f, comp, out->tau_d,
                                out->tau, &saturated))
      c->fault = MA_CTRL_FAULT_NUMERIC;
    /* friction identification: at t_{k-1}, the torque the joints lost (the compensations
     * applied less the raw residual) against that step's reference joint velocity */
    if (c->fault == MA_CTRL_FAULT_NONE && c->fid && raw_all) {
      const int before = MA(rt_sent_row)(c, p->dob_delay + 1);
      const int after = MA(rt_sent_row)(c, p->dob_delay);
      const real *fr_before = c->dob_fr_sent[before], *fr_after = c->dob_fr_sent[after];
      const real *jts_before = c->jts_sent[before], *jts_after = c->jts_sent[after];
      for (i = 0; i < MA_N; ++i) y[i] = C_(0.5) * (fr_before[i] + fr_after[i]) - raw[i];
      if (jts)
        for (i = 0; i < MA_N; ++i) y[i] += C_(0.5) * (jts_before[i] + jts_after[i]);
      (void)MA(ctrl_friction_add)(c, c->fr_dtheta_d_prev, y);
    }
    if (c->fault == MA_CTRL_FAULT_NONE) {
      for (i = 0; i < MA_NU; ++i) {
        c->integral[i] = integral_new[i];
        c->f_h_filtered[i] = out->f_h[i];
      }
      if (c->z_integral_on)
        for (i = 0; i < MA_NU; ++i) c->z_integral[i] = z_integral_new[i];
      c->filter_primed = 1;
      MA(rt_commit_observer_joints)(c, 0, MA_N, out->tau, out->tau_fr, jts ? out->tau_jts : NULL,
                                    dob_new, in->dtheta);
      if (jts)
        for (i = 0; i < MA_N; ++i) c->jts_estimate[i] = jts_new[i];
      for (i = 0; i < MA_N; ++i) c->fr_dtheta_d_prev[i] = v_d[i];
      for (i = 0; i < MA_NU; ++i) c->dob_f_prev[i] = in->f_h[i] - p->f_h_bias[i];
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
    clear(out->tau_jts, MA_N);
    safe_output(c, in, state_ok, trusted, out);
  }
  out->status = c->status;
  out->fault = c->fault;
  return c->fault == MA_CTRL_FAULT_NONE ? MA_CTRL_OK : MA_CTRL_FAULT;
}
