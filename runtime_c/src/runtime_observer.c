/* runtime_observer.c: the disturbance observer (its per-arm estimate, its raw estimate for the
 * friction identification, the state a good step commits) and the null-space posture term's
 * sigma, for ctrl_step and the board split. */
#include "runtime_internal.h"

/* Arm k's new observer estimate dob_new (its joints only) from its raw disturbance tau_d,raw (see
 * the header), with terms the arm's step terms of this step and dtheta its velocities; the
 * estimate unchanged until the observer has the history it needs. The raw estimate is formed
 * when the observer is on or a friction identification runs; then it is written to raw (the
 * arm's joints) and the return is 2, else 1. 0 when a value is not finite (the caller then
 * faults). */
int MA(rt_observe_arm)(MA(controller) *c, int k, const real *terms, const real *dtheta,
                       real *dob_new, real *raw) {
  const MA(ctrl_params) *p = &c->active;
  static const MA(arm_rnea_fn) rnea[MA_R] = MA_DIM(ARM_RNEAS);
  static const int offset[MA_R] = MA_DIM(ARM_OFFSETS);
  static const int joints[MA_R] = MA_DIM(ARM_JOINTS);
  real a[MA_DIM(N_ARM_MAX)], tau[MA_DIM(N_ARM_MAX)], b;
  /* every quantity at t_{k-1}: a centred there, the wrench sampled there, the torque the mean
   * of the two intervals around it (less its friction compensation: the history holds
   * tau - tau_fr) */
  const real *tau_before = c->dob_tau_sent[MA(rt_sent_row)(c, p->dob_delay + 1)];
  const real *tau_after = c->dob_tau_sent[MA(rt_sent_row)(c, p->dob_delay)];
  const int o = offset[k], n = joints[k];
  const real *fk = c->dob_f_prev + 6 * k;
  const int on = p->dob_cutoff > C_(0.0);
  int i, j;
  for (i = 0; i < n; ++i) dob_new[i] = c->dob_estimate[o + i];
  if (!((on || c->fid) && c->dob_steps > p->dob_delay + 1)) return 1;
  for (j = 0; j < MA_DIM(N_ARM_MAX); ++j)
    a[j] = j < n ? (dtheta[j] - c->dob_dtheta_prev[o + j]) / p->dt : C_(0.0);
  /* D a + E + J^T R_h f: one inverse dynamics at a against the hand's wrench */
  rnea[k](terms, a, fk, tau, &c->scratch->work);
  for (i = 0; i < n; ++i) {
    real v = tau[i] - C_(0.5) * (tau_before[o + i] + tau_after[o + i]);
    if (!isfinite(v)) return 0;
    raw[i] = v;
  }
  if (!on) return 2;
  b = c->dob_alpha;
  for (i = 0; i < n; ++i) {
    real v = dob_new[i] + b * (raw[i] - dob_new[i]);
    if (v > p->dob_max[o + i]) v = p->dob_max[o + i];
    if (v < -p->dob_max[o + i]) v = -p->dob_max[o + i];
    dob_new[i] = v;
  }
  return 2;
}

/* After a good step: the observer's joint state of joints o .. o+n-1 (the torque sent less its
 * friction compensation and the joint torque loop's, and those compensations, into a new row
 * of the histories; the estimate; the velocity the next acceleration differences against).
 * Called once per step (by ctrl_step for every joint, by a board for its arm's): it moves the
 * rings' head back one row, so the row written is the oldest, and no row is copied (shifting
 * the three histories of 12 joints was 252 moves a step, issue 29). tau_jts NULL: the loop is
 * off (its row holds 0, the torque is stored less tau_fr alone): it must hold 0 for the steps
 * it was off when a commit turns it on again. */
void MA(rt_commit_observer_joints)(MA(controller) *c, int o, int n, const real *tau,
                                   const real *tau_fr, const real *tau_jts, const real *dob_new,
                                   const real *dtheta) {
  static const real off[MA_N] = {C_(0.0)}; /* the loop's compensation when it is off */
  const real *comp = tau_jts ? tau_jts : off;
  const int row = (c->dob_head + MA_DOB_HISTORY - 1) & (MA_DOB_HISTORY - 1);
  int i;
  c->dob_head = row;
  for (i = 0; i < n; ++i) {
    /* read before the stores into c (which the compiler cannot tell apart from the inputs);
     * x - (+0) is x bit for bit (-0 included), so the loop off stores tau - tau_fr */
    const real fr = tau_fr[i], jts = comp[i];
    const real sent = tau[i] - fr - jts, estimate = dob_new[i], velocity = dtheta[i];
    c->dob_tau_sent[row][o + i] = sent;
    c->dob_fr_sent[row][o + i] = fr;
    c->jts_sent[row][o + i] = jts;
    c->dob_estimate[o + i] = estimate;
    c->dob_dtheta_prev[o + i] = velocity;
  }
}

/* The null-space posture term's sigma (see the header). A joint whose two gains are 0 gets +0
 * exactly (not -0 * e), so the gain-0 controller passes the sigma = 0 of the paper's law. */
void MA(rt_posture_sigma)(const MA(controller) *c, int first, int count, const real *theta,
                          const real *dtheta, real *sigma) {
  const MA(ctrl_params) *p = &c->active;
  int j;
  if (!c->posture_on) { /* the paper's law (every gain 0): no joint's gains read */
    for (j = 0; j < count; ++j) sigma[j] = C_(0.0);
    return;
  }
  for (j = 0; j < count; ++j) {
    const int i = first + j;
    sigma[j] = (p->ns_kp[i] == C_(0.0) && p->ns_kd[i] == C_(0.0))
                   ? C_(0.0)
                   : -p->ns_kp[i] * (theta[j] - p->ns_home[i]) - p->ns_kd[i] * dtheta[j];
  }
}
