/* runtime_board.c: the split step, one board per arm (board_*, see the header): each board
 * measures its arm, exchanges one message with the others, and computes its own torques. */
#include "runtime_internal.h"

static const MA(arm_measure_fn) arm_measure[MA_R] = MA_DIM(ARM_MEASURES);
static const MA(arm_torque_fn) arm_torque[MA_R] = MA_DIM(ARM_TORQUES);
static const MA(arm_torque_dls_fn) arm_torque_dls[MA_R] = MA_DIM(ARM_TORQUES_DLS);
static const int arm_offset[MA_R] = MA_DIM(ARM_OFFSETS);
static const int arm_joints[MA_R] = MA_DIM(ARM_JOINTS);

#define MSG_FAULT_MASK 0xffu
#define MSG_SATURATED 0x100u

int MA(board_init)(MA(board) *b, int arm, MA(ctrl_scratch) *scratch) {
  if (!b || !scratch) return MA_CTRL_ERR_NULL;
  if (arm < 0 || arm >= MA_R) return MA_CTRL_ERR_ARM;
  MA(ctrl_init)(&b->c, scratch);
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
  const MA(ctrl_params) *p;
  int i, n;
  if (!b || !in || !msg) return MA_CTRL_ERR_NULL;
  c = &b->c;
  p = &c->active;
  n = arm_joints[b->arm];
  c->status = 0u;
  /* the split step has no friction compensation, identification nor joint torque loop (see
   * the header) */
  b->trusted = c->committed == MA_CTRL_COMMITTED && c->scratch && !MA(rt_friction_on)(c) &&
               !c->fid && !MA(rt_jts_on)(c);
  /* no scratch (never initialised): nothing is computed, zero torque */
  b->state_ok = c->scratch &&
                MA(rt_state_usable)(c, arm_offset[b->arm], n, in->theta, in->dtheta, b->trusted);
  /* the checks of ctrl_step, on this arm's state and sensor (every board checks the references) */
  if (c->fault == MA_CTRL_FAULT_NONE) {
    if (!b->trusted) c->fault = MA_CTRL_FAULT_PARAMS;
    else if (!b->state_ok) c->fault = MA_CTRL_FAULT_STATE;
    else if (!all_finite(in->f_h, 6, p->f_max)) c->fault = MA_CTRL_FAULT_SENSOR;
    else if (!all_finite(in->z_d, MA_NU, p->ref_max) || !all_finite(in->u_d, MA_NU, p->ref_max) ||
             !all_finite(in->du_d, MA_NU, p->ref_max) || !all_finite(in->h_d, MA_NU, p->ref_max))
      c->fault = MA_CTRL_FAULT_REFERENCE;
  }
  if (c->fault == MA_CTRL_FAULT_NONE && !MA(rt_filter_wrench)(c, 6 * b->arm, 6, in->f_h, b->f_h))
    c->fault = MA_CTRL_FAULT_SENSOR;
  clear(msg->data, MA_DIM(MSG_NREAL));
  if (c->fault == MA_CTRL_FAULT_NONE) {
    real *d = msg->data;
    arm_measure[b->arm](in->theta, in->dtheta, b->f_h, d + MA_DIM(MSG_P_B), d + MA_DIM(MSG_R_B),
                        d + MA_DIM(MSG_S_B), d + MA_DIM(MSG_F_B), d + MA_DIM(MSG_W), b->terms,
                        &c->scratch->work);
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
  const MA(ctrl_params) *p = &c->active;
  const int trusted = b->trusted, o = arm_offset[b->arm], n = arm_joints[b->arm];
  const real *payload = trusted ? p->payload : MA(rt_payload_default);
  const real hold = trusted ? p->hold_damping : DEFAULT_HOLD_DAMPING;
  real damping = trusted ? p->damping : DEFAULT_DAMPING;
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
                        &c->scratch->work);
    MA(couple_control)(obj, zeros, zeros, payload, NULL, NULL, NULL, n_r, &c->scratch->work);
    arm_torque_dls[b->arm](b->terms, zeros, zeros, zeros, zeros, n_r, &damping, out->tau_pm,
                           NULL, &c->scratch->work);
    for (i = 0; i < n; ++i) {
      real t = out->tau_pm[i] - hold * in->dtheta[i];
      real lim = hold_limit(c, o + i, trusted);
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
  const MA(ctrl_params) *p;
  real p_b[3 * MA_R], R_b[9 * MA_R], s_b[6 * MA_R], f_b[6 * MA_R], obj[MA_DIM(NOBJECT)];
  real x_p[MA_NU], x_f[MA_NU], integral_new[MA_NU], z_integral_new[MA_NU], w_p[MA_NU], y_f[MA_NU];
  real m_x[6], n_r[6];
  real sigma[MA_DIM(N_ARM_MAX)], dob_new[MA_DIM(N_ARM_MAX)], raw[MA_DIM(N_ARM_MAX)];
  static const real no_friction[MA_DIM(N_ARM_MAX)] = {0};
  int i, k, arm, o, n, damped = 0, saturated = 0, saturated_any = 0, measured = 0;
  if (!b || !in || !msgs || !out) return MA_CTRL_ERR_NULL;
  c = &b->c;
  p = &c->active;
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
      damped |= !(out->manipulability[k] >= p->manipulability_min);
      saturated_any |= (msgs[k]->flags & MSG_SATURATED) != 0u;
    }
    for (i = 0; i < 6; ++i) out->f_h[i] = b->f_h[i];
    /* the couple, as on every board: measurement, the law's object-space part, coupling */
    MA(couple)(p_b, R_b, s_b, f_b, in->du_d, p->payload, out->z_c, out->R_a, out->u_c,
               out->h_c, obj, &c->scratch->work);
    measured = 1;
    MA(rt_object_law)(c, in->z_d, in->u_d, in->du_d, in->h_d, out->z_c, out->u_c, out->h_c,
                      out->R_a, saturated_any, integral_new, z_integral_new, x_p, x_f);
    MA(couple_control)(obj, x_p, x_f, p->payload, w_p, y_f, m_x, n_r, &c->scratch->work);
    /* this arm's torques */
    MA(rt_posture_sigma)(c, o, n, in->theta, in->dtheta, sigma);
    if (damped) {
      arm_torque_dls[arm](b->terms, sigma, w_p + 6 * arm, y_f + 6 * arm, m_x, n_r, &p->damping,
                          out->tau_pm, out->tau_f, &c->scratch->work);
      c->status |= MA_CTRL_DAMPED;
    } else {
      arm_torque[arm](b->terms, sigma, w_p + 6 * arm, y_f + 6 * arm, m_x, n_r, out->tau_pm,
                      out->tau_f, &c->scratch->work);
    }
    if (!MA(rt_observe_arm)(c, arm, b->terms, in->dtheta, dob_new, raw)) {
      c->fault = MA_CTRL_FAULT_NUMERIC;
      for (i = 0; i < n; ++i) dob_new[i] = c->dob_estimate[o + i];
    }
    for (i = 0; i < n; ++i) out->tau_d[i] = p->dob_cutoff > C_(0.0) ? dob_new[i] : C_(0.0);
    if (c->fault == MA_CTRL_FAULT_NONE &&
        !MA(rt_saturate_torque)(p->tau_max + o, n, out->tau_pm, out->tau_f, no_friction,
                                out->tau_d, out->tau, &saturated))
      c->fault = MA_CTRL_FAULT_NUMERIC;
    if (c->fault == MA_CTRL_FAULT_NONE) {
      for (i = 0; i < MA_NU; ++i) c->integral[i] = integral_new[i];
      if (c->z_integral_on)
        for (i = 0; i < MA_NU; ++i) c->z_integral[i] = z_integral_new[i];
      for (i = 0; i < 6; ++i) {
        c->f_h_filtered[6 * arm + i] = b->f_h[i];
        c->dob_f_prev[6 * arm + i] = in->f_h[i] - p->f_h_bias[6 * arm + i];
      }
      c->filter_primed = 1;
      MA(rt_commit_observer_joints)(c, o, n, out->tau, no_friction, NULL, dob_new, in->dtheta);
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
