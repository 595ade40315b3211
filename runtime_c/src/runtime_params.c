/* runtime_params.c: the parameters: ctrl_defaults, ctrl_init, ctrl_validate (every check the
 * law relies on), ctrl_commit, ctrl_params_get and ctrl_set_contact_frame (the committed copy
 * the runtime reads),
 * ctrl_reset (the state), ctrl_payload_valid and ctrl_damping_min; and the model's default
 * tables the other files read. */
#include "runtime_internal.h"

const real MA(rt_q_lower)[MA_N] = MA_DIM(JOINT_LOWER);
const real MA(rt_q_upper)[MA_N] = MA_DIM(JOINT_UPPER);
/* The descriptions' joint torque and speed limits; 1e9 stands for "none given". */
const real MA(rt_tau_limit)[MA_N] = MA_DIM(TAU_MAX);
const real MA(rt_qd_limit)[MA_N] = MA_DIM(QD_MAX);
static const real home_default[MA_N] = MA_DIM(HOME);
const real MA(rt_payload_default)[MA_NPAYLOAD] = MA_DIM(PAYLOAD_DEFAULT);

/* A first-order low-pass's coefficient 1 - exp(-2 pi f_c dt) (0 at f_c = 0). */
static real low_pass_alpha(real f_c, real dt) { return -M_(expm1)(-TWO_PI * f_c * dt); }

/* *p into the committed copy, and what the step reads derived from it once here (by ctrl_init
 * from the defaults, by ctrl_commit from accepted parameters): the flags of the optional terms
 * and the filters' coefficients (they were 7 r + 1 expm1 calls a step: each wrist component's,
 * each arm's observer's, the joint torque loop's). */
static void activate(MA(controller) *c, const MA(ctrl_params) *from) {
  const MA(ctrl_params) *p = &c->active;
  int i;
  if (from != p) c->active = *from;
  c->z_integral_on = 0;
  for (i = 0; i < MA_NU; ++i) c->z_integral_on |= p->ki_z[i] > C_(0.0);
  c->friction_on = MA(rt_friction_nonzero)(p);
  c->posture_on = 0;
  for (i = 0; i < MA_N; ++i) c->posture_on |= p->ns_kp[i] != C_(0.0) || p->ns_kd[i] != C_(0.0);
  for (i = 0; i < MA_NU; ++i) c->f_h_alpha[i] = low_pass_alpha(p->f_h_cutoff[i], p->dt);
  c->dob_alpha = low_pass_alpha(p->dob_cutoff, p->dt);
  c->jts_alpha = p->jts_cutoff > C_(0.0) ? low_pass_alpha(p->jts_cutoff, p->dt) : C_(1.0);
}

void MA(ctrl_defaults)(MA(ctrl_params) *p) {
  int i;
  if (!p) return;
  for (i = 0; i < MA_NU; ++i) {
    p->kp[i] = C_(400.0);
    p->kd[i] = C_(40.0);
    p->kf[i] = C_(1.0);
    p->ki[i] = C_(5.0);
    p->kv[i] = C_(0.0);
    p->integral_max[i] = C_(50.0);
    p->ki_z[i] = C_(0.0);
    p->z_integral_max[i] = C_(0.1);
    p->f_h_bias[i] = C_(0.0);
    p->f_h_cutoff[i] = C_(0.0);
  }
  p->dob_cutoff = C_(0.0);
  p->dob_delay = 0;
  for (i = 0; i < MA_NPAYLOAD; ++i) p->payload[i] = MA(rt_payload_default)[i];
  for (i = 0; i < 6; ++i) p->s_e[i] = (i == 2) ? 0 : 1;
  for (i = 0; i < (int)(sizeof p->s_i / sizeof p->s_i[0]); ++i) p->s_i[i] = 0;
  p->ff_force_dirs = 0;
  for (i = 0; i < 9; ++i) p->R_e[i] = (i % 4 == 0) ? C_(1.0) : C_(0.0);
  p->dt = C_(0.007);
  p->u_lag = C_(0.0);
  for (i = 0; i < MA_N; ++i) {
    p->tau_max[i] = default_tau_max(i);
    p->q_min[i] = MA(rt_q_lower)[i];
    p->q_max[i] = MA(rt_q_upper)[i];
    p->qd_max[i] = default_qd_max(i);
    p->dob_max[i] = C_(0.5) * p->tau_max[i];
    p->ns_kp[i] = C_(0.0);
    p->ns_kd[i] = C_(0.0);
    p->ns_home[i] = home_default[i];
    p->fr_viscous[i] = p->fr_coulomb_pos[i] = p->fr_coulomb_neg[i] = C_(0.0);
    p->jts_armature[i] = C_(0.0);
  }
  p->fr_width = C_(0.05);
  p->jts_gain = C_(0.0);
  p->jts_cutoff = C_(0.0);
  p->manipulability_min = C_(0.01);
  p->damping = DEFAULT_DAMPING;
  p->f_max = C_(5000.0);
  p->ref_max = C_(1e6);
  p->hold_damping = DEFAULT_HOLD_DAMPING;
}

int MA(ctrl_init)(MA(controller) *c, MA(ctrl_scratch) *scratch) {
  if (!c || !scratch) return MA_CTRL_ERR_NULL;
  MA(ctrl_defaults)(&c->active); /* in place: no second copy on the stack */
  activate(c, &c->active);
  c->committed = 0u; /* the caller commits (see the header: code that forgets faults) */
  c->tare = NULL;
  c->ident = NULL;
  c->fid = NULL;
  c->scratch = scratch;
  MA(ctrl_reset)(c);
  return MA_CTRL_OK;
}

void MA(ctrl_params_get)(const MA(controller) *c, MA(ctrl_params) *p) {
  if (c && p) *p = c->active;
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

/* |c - c_0| within MA_PAYLOAD_COM_FACTOR radii of gyration of the described object (at least
 * MA_PAYLOAD_COM_MIN): a centre of mass the object's own extent cannot hold is a data error. */
static int com_within_reach(const real p[MA_NPAYLOAD]) {
  const real *d = MA(rt_payload_default);
  real reach = C_(MA_PAYLOAD_COM_FACTOR) * M_(sqrt)((d[4] + d[5] + d[6]) / d[0]), e2 = C_(0.0);
  int i;
  if (!(reach >= C_(MA_PAYLOAD_COM_MIN))) reach = C_(MA_PAYLOAD_COM_MIN);
  for (i = 1; i < 4; ++i) e2 += (p[i] - d[i]) * (p[i] - d[i]);
  return e2 <= reach * reach;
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
  if (!com_within_reach(p)) return 0;
  /* within MA_PAYLOAD_MASS_FACTOR of the description's object, in mass and inertia trace */
  if (!(p[0] <= C_(MA_PAYLOAD_MASS_FACTOR) * MA(rt_payload_default)[0])) return 0;
  if (!(p[4] + p[5] + p[6] <= C_(MA_PAYLOAD_MASS_FACTOR) * (MA(rt_payload_default)[4] +
                                                            MA(rt_payload_default)[5] +
                                                            MA(rt_payload_default)[6])))
    return 0;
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

/* The gains within MA_LOOP_GAIN_MAX (per sample: kp dt^2, kd dt, ki dt and the null-space
 * pair) and MA_PARAM_MAX (kf, kv, hold_damping); dt is valid here. */
static int loop_gains_plausible(const MA(ctrl_params) *p) {
  const real g = C_(MA_LOOP_GAIN_MAX), big = C_(MA_PARAM_MAX), dt = p->dt;
  int i;
  for (i = 0; i < MA_NU; ++i)
    if (p->kp[i] * dt * dt > g || p->kd[i] * dt > g || p->ki[i] * dt > g || p->kf[i] > big ||
        p->kv[i] > big)
      return 0;
  for (i = 0; i < MA_N; ++i)
    if (p->ns_kp[i] * dt * dt > g || p->ns_kd[i] * dt > g) return 0;
  return p->hold_damping <= big;
}

int MA(ctrl_validate)(const MA(ctrl_params) *p) {
  int i;
  if (!p) return MA_CTRL_ERR_NULL;
  if (!finite_nonneg(p->kp, MA_NU) || !finite_nonneg(p->kd, MA_NU) ||
      !finite_nonneg(p->kf, MA_NU) || !finite_nonneg(p->ki, MA_NU) ||
      !finite_nonneg(p->kv, MA_NU) || !finite_nonneg(&p->hold_damping, 1) ||
      !finite_nonneg(p->ns_kp, MA_N) || !finite_nonneg(p->ns_kd, MA_N))
    return MA_CTRL_ERR_GAIN;
  if (!finite_positive(&p->dt, 1)) return MA_CTRL_ERR_PERIOD;
  if (!finite_nonneg(&p->u_lag, 1) || p->u_lag > C_(MA_U_LAG_MAX_STEPS) * p->dt)
    return MA_CTRL_ERR_PERIOD;
  if (!loop_gains_plausible(p)) return MA_CTRL_ERR_GAIN;
  if (!finite_positive(p->tau_max, MA_N) || !finite_positive(p->integral_max, MA_NU) ||
      !finite_positive(p->qd_max, MA_N) || !finite_positive(&p->f_max, 1) ||
      !finite_positive(&p->ref_max, 1))
    return MA_CTRL_ERR_LIMIT;
  /* f_max is the sensor's range, the integrator's to choose (and what lets the numeric-fault
   * path be exercised); the rest have no use beyond MA_PARAM_MAX */
  if (p->ref_max > C_(MA_PARAM_MAX)) return MA_CTRL_ERR_LIMIT;
  for (i = 0; i < MA_NU; ++i) if (p->integral_max[i] > C_(MA_PARAM_MAX)) return MA_CTRL_ERR_LIMIT;
  for (i = 0; i < MA_N; ++i) if (p->tau_max[i] > C_(MA_PARAM_MAX)) return MA_CTRL_ERR_LIMIT;
  for (i = 0; i < MA_N; ++i) {
    if (!isfinite(p->q_min[i]) || !isfinite(p->q_max[i]) || p->q_min[i] >= p->q_max[i])
      return MA_CTRL_ERR_LIMIT;
    /* the posture must be reachable where the term acts (a narrowed range keeps the default
     * valid while the term is off) */
    if (!isfinite(p->ns_home[i]) ||
        ((p->ns_kp[i] != C_(0.0) || p->ns_kd[i] != C_(0.0)) &&
         !(p->ns_home[i] >= p->q_min[i] && p->ns_home[i] <= p->q_max[i])))
      return MA_CTRL_ERR_LIMIT;
  }
  for (i = 0; i < 6; ++i) if (p->s_e[i] != 0 && p->s_e[i] != 1) return MA_CTRL_ERR_SELECTION;
  for (i = 0; i < MA_NU - 6; ++i) if (p->s_i[i] != 0 && p->s_i[i] != 1) return MA_CTRL_ERR_SELECTION;
  if (p->ff_force_dirs != 0 && p->ff_force_dirs != 1) return MA_CTRL_ERR_SELECTION;
  if (!is_rotation(p->R_e)) return MA_CTRL_ERR_FRAME;
  if (!finite_nonneg(&p->manipulability_min, 1) || !finite_positive(&p->damping, 1) ||
      p->damping < MA(ctrl_damping_min)() || p->damping > C_(MA_PARAM_MAX))
    return MA_CTRL_ERR_SINGULAR;
  /* cutoff: 0 (off) up to the Nyquist frequency 1 / (2 dt); dt is valid here */
  if (!finite_nonneg(p->f_h_cutoff, MA_NU)) return MA_CTRL_ERR_FILTER;
  for (i = 0; i < MA_NU; ++i)
    if (p->f_h_cutoff[i] * p->dt > C_(0.5)) return MA_CTRL_ERR_FILTER;
  if (!all_finite(p->f_h_bias, MA_NU, p->f_max)) return MA_CTRL_ERR_BIAS;
  if (!finite_nonneg(&p->dob_cutoff, 1) || p->dob_cutoff * p->dt > C_(0.5) ||
      p->dob_delay < 0 || p->dob_delay > MA_DOB_HISTORY - 2 || !finite_positive(p->dob_max, MA_N))
    return MA_CTRL_ERR_OBSERVER;
  for (i = 0; i < MA_N; ++i) if (p->dob_max[i] > C_(MA_PARAM_MAX)) return MA_CTRL_ERR_OBSERVER;
  if (!MA(ctrl_payload_valid)(p->payload)) return MA_CTRL_ERR_PAYLOAD;
  if (!MA(rt_friction_valid)(p)) return MA_CTRL_ERR_FRICTION; /* tau_max is valid here */
  /* the joint torque loop: the gain within the loop's bound, the cutoff up to Nyquist */
  if (!finite_nonneg(&p->jts_gain, 1) || p->jts_gain > C_(MA_JTS_GAIN_MAX) ||
      !finite_nonneg(&p->jts_cutoff, 1) || p->jts_cutoff * p->dt > C_(0.5) ||
      !finite_nonneg(p->jts_armature, MA_N))
    return MA_CTRL_ERR_JTS;
  for (i = 0; i < MA_N; ++i) if (p->jts_armature[i] > C_(MA_PARAM_MAX)) return MA_CTRL_ERR_JTS;
  /* the pose integral: a sampled triple integrator is unstable for any plant once ki_z dt^3
   * exceeds the real-axis bound the other loop gains share */
  if (!finite_nonneg(p->ki_z, MA_NU) || !finite_positive(p->z_integral_max, MA_NU))
    return MA_CTRL_ERR_POSE_INTEGRAL;
  for (i = 0; i < MA_NU; ++i)
    if (p->ki_z[i] * p->dt * p->dt * p->dt > C_(MA_LOOP_GAIN_MAX) ||
        p->z_integral_max[i] > C_(MA_PARAM_MAX))
      return MA_CTRL_ERR_POSE_INTEGRAL;
  return MA_CTRL_OK;
}

int MA(ctrl_commit)(MA(controller) *c, const MA(ctrl_params) *p) {
  int rc;
  if (!c || !p) return MA_CTRL_ERR_NULL;
  rc = MA(ctrl_validate)(p);
  if (rc != MA_CTRL_OK) {
    c->committed = 0u;
    return rc;
  }
  activate(c, p);
  c->committed = MA_CTRL_COMMITTED;
  return MA_CTRL_OK;
}

int MA(ctrl_set_contact_frame)(MA(controller) *c, const MA(real) R_e[9]) {
  int i;
  if (!c || !R_e) return MA_CTRL_ERR_NULL;
  if (!is_rotation(R_e)) {
    c->committed = 0u;
    return MA_CTRL_ERR_FRAME;
  }
  for (i = 0; i < 9; ++i) c->active.R_e[i] = R_e[i];
  return MA_CTRL_OK;
}

void MA(ctrl_reset)(MA(controller) *c) {
  int i;
  if (!c) return;
  for (i = 0; i < MA_NU; ++i) {
    c->integral[i] = C_(0.0);
    c->z_integral[i] = C_(0.0);
    c->f_h_filtered[i] = C_(0.0);
  }
  c->filter_primed = 0;
  for (i = 0; i < MA_N; ++i) {
    int k;
    c->dob_estimate[i] = C_(0.0);
    c->dob_dtheta_prev[i] = C_(0.0);
    c->fr_dtheta_d_prev[i] = C_(0.0);
    c->jts_estimate[i] = C_(0.0);
    for (k = 0; k < MA_DOB_HISTORY; ++k)
      c->dob_tau_sent[k][i] = c->dob_fr_sent[k][i] = c->jts_sent[k][i] = C_(0.0);
  }
  for (i = 0; i < MA_NU; ++i) c->dob_f_prev[i] = C_(0.0);
  c->dob_steps = 0;
  c->dob_head = 0;
  c->saturated_last = 0;
  c->fault = MA_CTRL_FAULT_NONE;
  c->status = 0u;
}
