/* test_jts.c: joint torque sensing (multiarm_runtime.h, "Joint torque sensing"): off (the
 * default, and jts_gain = 0 with the other fields set) gives the torques of before bit for bit
 * and never reads tau_s; on, the friction of a recorded vector is cancelled (unfiltered: exactly
 * after the delay; filtered: to a bound), with the rotor share subtracted and the friction
 * feedforward not counted twice; every bad parameter is refused at commit (MA_CTRL_ERR_JTS);
 * a NaN or out-of-range tau_s is a SENSOR fault and never a NaN torque; the split step refuses
 * the loop. */
#include "test_util.h"

static controller c, ref;
static ctrl_params cp, refp;

/* The recorded friction of joint i: a fraction of its limit, both signs (N m). */
static real friction_of(const controller *k, int i) {
  return (real)0.03 * k->active.tau_max[i] * (real)((i % 3) - 1 + (i % 2 ? 0.5 : 0.0));
}

/* A slowly varying joint velocity (so the rotor share a = delta dtheta / dt is not zero). */
static void vary(ctrl_input *in, const ctrl_input *base, int k) {
  int i;
  for (i = 0; i < MA_N; ++i)
    in->dtheta[i] = base->dtheta[i] + (real)0.002 * (real)sin(0.05 * (double)(k * (i + 1)));
}

/* Off: jts_gain 0 with a cutoff, rotor inertias and a NaN tau_s gives the default controller's
 * outputs bit for bit, and tau_jts = 0. */
static void test_off_unchanged(void) {
  ctrl_input in, base;
  ctrl_output a, b;
  int k, i;
  t_init(&c, &cp);
  t_init(&ref, &refp);
  cp.dob_cutoff = refp.dob_cutoff = (real)5.0; /* the observer's history is touched too */
  cp.jts_cutoff = (real)20.0;
  for (i = 0; i < MA_N; ++i) cp.jts_armature[i] = (real)0.5;
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK && MA(ctrl_commit)(&ref, &refp) == MA_CTRL_OK, "commit");
  t_nominal_input(&c, &base);
  in = base;
  for (k = 0; k < 40; ++k) {
    vary(&in, &base, k);
    for (i = 0; i < MA_N; ++i) in.tau_s[i] = (real)NAN;
    CHECK(MA(ctrl_step)(&ref, &in, &a) == MA_CTRL_OK, "default step %d", k);
    CHECK(MA(ctrl_step)(&c, &in, &b) == MA_CTRL_OK, "gain-0 step %d (tau_s not read)", k);
    CHECK(memcmp(a.tau, b.tau, sizeof a.tau) == 0, "bit for bit at step %d", k);
    CHECK(memcmp(a.tau_d, b.tau_d, sizeof a.tau_d) == 0, "observer bit for bit at step %d", k);
    CHECK(t_all_zero(b.tau_jts, MA_N), "tau_jts 0 at step %d", k);
  }
}

/* On: the sensor reads the held command less a recorded friction and the rotor's share; the
 * loop's compensation tau_jts converges to the friction less the feedforward held, so the
 * torque is the gain-0 one plus the friction. */
static void run_cancel(int delay, real cutoff, int feedforward, double tol, int steps) {
  ctrl_input in, base;
  ctrl_output on, off;
  real sent[MA_DOB_HISTORY][MA_N], prev_dtheta[MA_N];
  int k, i, j;
  t_init(&c, &cp);
  t_init(&ref, &refp);
  cp.dob_delay = refp.dob_delay = delay;
  cp.jts_gain = (real)1.0;
  cp.jts_cutoff = cutoff;
  for (i = 0; i < MA_N; ++i) cp.jts_armature[i] = (real)(0.2 + 0.1 * i);
  if (feedforward)
    for (i = 0; i < MA_N; ++i)
      cp.fr_viscous[i] = refp.fr_viscous[i] = (real)0.3, cp.fr_coulomb_pos[i] = refp.fr_coulomb_pos[i] =
          (real)0.5, cp.fr_coulomb_neg[i] = refp.fr_coulomb_neg[i] = (real)-0.5;
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK && MA(ctrl_commit)(&ref, &refp) == MA_CTRL_OK, "commit on");
  t_nominal_input(&c, &base);
  for (i = 0; i < MA_NU; ++i) base.u_d[i] = (real)0.02 * (real)((i % 3) - 1);
  in = base;
  memset(sent, 0, sizeof sent);
  for (i = 0; i < MA_N; ++i) prev_dtheta[i] = base.dtheta[i];
  for (k = 0; k < steps; ++k) {
    vary(&in, &base, k);
    /* the link-side torque at t_k: the command held over [t_{k-1}, t_k) (sent `delay` steps
     * before the last) less the friction and the rotor's share of the acceleration */
    for (i = 0; i < MA_N; ++i) {
      const real a = (in.dtheta[i] - prev_dtheta[i]) / cp.dt;
      in.tau_s[i] = sent[delay][i] - friction_of(&c, i) - cp.jts_armature[i] * a;
    }
    CHECK(MA(ctrl_step)(&c, &in, &on) == MA_CTRL_OK, "on: step %d fault %d", k, on.fault);
    CHECK(MA(ctrl_step)(&ref, &in, &off) == MA_CTRL_OK, "off: step %d", k);
    CHECK(t_all_finite(on.tau, MA_N), "finite");
    for (j = MA_DOB_HISTORY - 1; j > 0; --j)
      for (i = 0; i < MA_N; ++i) sent[j][i] = sent[j - 1][i];
    for (i = 0; i < MA_N; ++i) sent[0][i] = on.tau[i];
    for (i = 0; i < MA_N; ++i) prev_dtheta[i] = in.dtheta[i];
  }
  for (i = 0; i < MA_N; ++i) {
    const double f = (double)friction_of(&c, i);
    CHECK(fabs((double)(on.tau_fr[i] + on.tau_jts[i]) - f) <= tol * (1.0 + fabs(f)),
          "delay %d cutoff %g ff %d: tau_fr + tau_jts [%d] %g vs the friction %g", delay,
          (double)cutoff, feedforward, i, (double)(on.tau_fr[i] + on.tau_jts[i]), f);
    CHECK(fabs((double)(on.tau[i] - off.tau[i]) - (f - (double)off.tau_fr[i])) <=
              tol * (1.0 + fabs(f)),
          "the torque carries the friction less the feedforward [%d]", i);
  }
}

static void test_friction_cancelled(void) {
  run_cancel(0, (real)0.0, 0, 1e3 * T_TOL, 10);  /* unfiltered: exact once the history is in */
  run_cancel(1, (real)0.0, 0, 1e3 * T_TOL, 10);  /* with the actuation delay */
  run_cancel(1, (real)0.0, 1, 1e3 * T_TOL, 10);  /* the feedforward not counted twice */
  run_cancel(1, (real)10.0, 0, 1e-3, 400);       /* 10 Hz at 7 ms: within 1e-3 after 2.8 s */
}

/* Every bad joint torque parameter is refused at commit, and the step then faults (PARAMS). */
static void test_bad_parameters(void) {
  const real bad_gain[] = {(real)-0.1, (real)(MA_JTS_GAIN_MAX * 1.0001), (real)NAN, (real)INFINITY};
  ctrl_input in;
  ctrl_output out;
  unsigned k;
  for (k = 0; k < sizeof bad_gain / sizeof bad_gain[0]; ++k) {
    t_init(&c, &cp);
    cp.jts_gain = bad_gain[k];
    CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_ERR_JTS, "gain %g refused", (double)bad_gain[k]);
    t_nominal_input(&c, &in);
    CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_FAULT && out.fault == MA_CTRL_FAULT_PARAMS,
          "and the step faults (PARAMS)");
    CHECK(t_all_finite(out.tau, MA_N), "with a finite torque");
  }
  t_init(&c, &cp);
  cp.jts_gain = (real)MA_JTS_GAIN_MAX;
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK, "the bound itself accepted");
  cp.jts_cutoff = (real)(0.5 / (double)cp.dt) * (real)1.001;
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_ERR_JTS, "a cutoff above Nyquist refused");
  cp.jts_cutoff = (real)-1.0;
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_ERR_JTS, "a negative cutoff refused");
  cp.jts_cutoff = (real)0.0;
  cp.jts_armature[MA_N - 1] = (real)-0.01;
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_ERR_JTS, "a negative rotor inertia refused");
  cp.jts_armature[MA_N - 1] = (real)NAN;
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_ERR_JTS, "a NaN rotor inertia refused");
  cp.jts_armature[MA_N - 1] = (real)(2.0 * MA_PARAM_MAX);
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_ERR_JTS, "a rotor inertia beyond MA_PARAM_MAX refused");
  cp.jts_armature[MA_N - 1] = (real)0.1;
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK, "valid again");
}

/* A NaN or out-of-range tau_s with the loop on is a SENSOR fault with the safe output, never
 * a NaN torque; a large finite one is clamped (|f| <= tau_max). */
static void test_bad_tau_s(void) {
  ctrl_input in;
  ctrl_output out;
  int i, k;
  t_init(&c, &cp);
  cp.jts_gain = (real)1.0;
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK, "commit");
  t_nominal_input(&c, &in);
  for (k = 0; k < 5; ++k) {
    for (i = 0; i < MA_N; ++i) in.tau_s[i] = (real)(0.9 * (double)cp.f_max) * (real)(k % 2 ? 1 : -1);
    CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_OK, "large tau_s: step %d", k);
    CHECK(t_all_finite(out.tau, MA_N), "finite torque");
    for (i = 0; i < MA_N; ++i)
      CHECK(fabs((double)c.jts_estimate[i]) <= (double)cp.tau_max[i], "estimate clamped [%d]", i);
  }
  in.tau_s[3] = (real)NAN;
  CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_FAULT && out.fault == MA_CTRL_FAULT_SENSOR,
        "NaN tau_s: SENSOR fault (%d)", out.fault);
  CHECK(t_all_finite(out.tau, MA_N) && (out.status & MA_CTRL_HOLD), "the safe output, finite");
  CHECK(t_all_zero(out.tau_jts, MA_N), "no compensation in the safe output");
  MA(ctrl_reset)(&c);
  in.tau_s[3] = (real)2.0 * cp.f_max;
  CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_FAULT && out.fault == MA_CTRL_FAULT_SENSOR,
        "tau_s beyond f_max: SENSOR fault");
  CHECK(t_all_finite(out.tau, MA_N), "finite");
  MA(ctrl_reset)(&c);
  in.tau_s[3] = (real)0.0;
  CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_OK, "after reset, good again");
  CHECK(t_all_zero(c.jts_estimate, MA_N), "estimate restarted by the reset");
}

/* The split step has no tau_s input: a board with the loop on faults (PARAMS). */
static void test_board_refuses(void) {
  static MA(board) b;
  MA(board_input) in;
  MA(msg_up) msg;
  MA(board_init)(&b, 0, &t_scratch);
  MA(ctrl_params_get)(&b.c, &cp);
  cp.jts_gain = (real)0.5;
  CHECK(MA(ctrl_commit)(&b.c, &cp) == MA_CTRL_OK, "valid for ctrl_step");
  memset(&in, 0, sizeof in);
  CHECK(MA(board_step_measure)(&b, &in, &msg) == MA_CTRL_FAULT, "board faults");
  CHECK(b.c.fault == MA_CTRL_FAULT_PARAMS, "with PARAMS: %d", b.c.fault);
}

int main(void) {
  test_off_unchanged();
  test_friction_cancelled();
  test_bad_parameters();
  test_bad_tau_s();
  test_board_refuses();
  return t_report("test_jts");
}
