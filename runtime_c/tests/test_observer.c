/* test_observer.c: the joint disturbance observer's C behaviour (its numbers against Pinocchio
 * are checked in tests/test_runtime.py through the Python binding).
 *  - off by default (dob_cutoff 0): tau_d is zero and the torque is that of a controller whose
 *    observer was never configured, step for step, also when dob_delay / dob_max are changed;
 *  - validation (ERR_OBSERVER): cutoff negative, NaN or above 1 / (2 dt); delay negative or
 *    beyond MA_DOB_HISTORY - 2; dob_max not positive and finite;
 *  - on: no estimate before enough history (dob_delay + 2 steps), then tau = sat(tau_pm + tau_f -
 *    tau_d) exactly, |tau_d| <= dob_max, finite; ctrl_reset clears the state. */
#include "test_util.h"

static controller c, c_ref;
static ctrl_params cp, c_refp;
static ctrl_input in;
static ctrl_output out, out_ref;

static void test_off_is_no_observer(void) {
  int k, i, same = 1;
  t_init(&c, &cp);
  t_init(&c_ref, &c_refp);
  CHECK(MA(ctrl_commit)(&c_ref, &c_refp) == MA_CTRL_OK, "the unconfigured controller commits");
  t_nominal_input(&c, &in);
  cp.dob_delay = 2;
  for (i = 0; i < MA_N; ++i) cp.dob_max[i] = (real)1;
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK, "delay 2 and dob_max 1 validate with the observer off");
  for (k = 0; k < 6; ++k) {
    for (i = 0; i < MA_N; ++i) in.dtheta[i] = (real)0.01 * (real)(k * (i % 3));
    MA(ctrl_step)(&c, &in, &out);
    MA(ctrl_step)(&c_ref, &in, &out_ref);
    for (i = 0; i < MA_N; ++i) same &= out.tau[i] == out_ref.tau[i] && out.tau_d[i] == (real)0;
  }
  CHECK(same, "observer off: tau equals the unconfigured controller's and tau_d = 0");
}

static void test_validation(void) {
  int i;
  t_init(&c, &cp);
  cp.dob_cutoff = (real)-1;
  CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_ERR_OBSERVER, "negative cutoff refused");
  cp.dob_cutoff = (real)NAN;
  CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_ERR_OBSERVER, "NaN cutoff refused");
  cp.dob_cutoff = (real)0.6 / cp.dt;
  CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_ERR_OBSERVER, "cutoff above 1 / (2 dt) refused");
  cp.dob_cutoff = (real)10;
  CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_OK, "10 Hz accepted");
  cp.dob_delay = -1;
  CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_ERR_OBSERVER, "negative delay refused");
  cp.dob_delay = MA_DOB_HISTORY - 1;
  CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_ERR_OBSERVER, "delay beyond the history refused");
  cp.dob_delay = MA_DOB_HISTORY - 2;
  CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_OK, "the longest delay accepted");
  for (i = 0; i < MA_N; ++i) cp.dob_max[i] = (real)1;
  cp.dob_max[MA_N - 1] = (real)0;
  CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_ERR_OBSERVER, "dob_max 0 refused");
  cp.dob_max[MA_N - 1] = (real)INFINITY;
  CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_ERR_OBSERVER, "dob_max inf refused");
}

static void test_on(void) {
  int k, i, late = 1, exact = 1, bounded = 1;
  t_init(&c, &cp);
  t_nominal_input(&c, &in);
  cp.dob_cutoff = (real)20;
  cp.dob_delay = 1;
  for (i = 0; i < MA_N; ++i) cp.dob_max[i] = (real)3;
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK, "observer on validates");
  for (k = 0; k < 12; ++k) {
    for (i = 0; i < MA_N; ++i) in.dtheta[i] = (real)0.05 * (real)((k + i) % 4) - (real)0.05;
    CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_OK, "step %d OK", k);
    for (i = 0; i < MA_N; ++i) {
      real want = out.tau_pm[i] + out.tau_f[i] - out.tau_d[i];
      if (want > cp.tau_max[i]) want = cp.tau_max[i];
      if (want < -cp.tau_max[i]) want = -cp.tau_max[i];
      exact &= out.tau[i] == want;
      bounded &= isfinite(out.tau_d[i]) && fabs((double)out.tau_d[i]) <= (double)cp.dob_max[i];
      if (k < cp.dob_delay + 2) late &= out.tau_d[i] == (real)0;
    }
  }
  CHECK(late, "no estimate before dob_delay + 2 steps of history");
  CHECK(exact, "tau = sat(tau_pm + tau_f - tau_d)");
  CHECK(bounded, "|tau_d| <= dob_max, finite");
  MA(ctrl_reset)(&c);
  for (i = 0; i < MA_N; ++i) CHECK(c.dob_estimate[i] == (real)0, "reset clears the estimate");
  CHECK(c.dob_steps == 0, "reset clears the history count");
}

int main(void) {
  test_off_is_no_observer();
  test_validation();
  test_on();
  return t_report("test_observer");
}
