/* test_velocity_lag.c: the velocity lag e_u allows for (multiarm_runtime.h, "Velocity lag"):
 * off (the default) the torques are those of the paper's e_u = u_d - u_c bit for bit; on, the
 * law equals the paper's fed with the delayed reference u_d - u_lag du_d (tau_pm and tau_f: the
 * friction compensation, which takes u_d itself, is left out of the comparison); outside
 * [0, MA_U_LAG_MAX_STEPS dt] or not finite it is refused at commit (MA_CTRL_ERR_PERIOD). */
#include "test_util.h"

static controller c, ref;
static ctrl_params cp, refp;

/* A moving reference: u_d and du_d on every object component (the internal blocks zero). */
static void moving_reference(ctrl_input *in) {
  int i;
  for (i = 0; i < 6; ++i) {
    in->u_d[i] = (real)(0.02 * (i + 1));
    in->du_d[i] = (real)(0.3 - 0.1 * i);
  }
  for (i = 6; i < MA_NU; ++i) in->u_d[i] = in->du_d[i] = (real)0;
}

static void test_off_by_default_is_the_papers_law(void) {
  ctrl_input in;
  ctrl_output a, b;
  t_init(&c, &cp);
  CHECK(cp.u_lag == (real)0, "off by default");
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK, "commit the defaults");
  t_nominal_input(&c, &in);
  moving_reference(&in);
  CHECK(MA(ctrl_step)(&c, &in, &a) == MA_CTRL_OK, "step");
  MA(ctrl_reset)(&c);
  cp.u_lag = (real)0;
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK, "commit 0");
  CHECK(MA(ctrl_step)(&c, &in, &b) == MA_CTRL_OK, "step again");
  CHECK(memcmp(a.tau, b.tau, sizeof a.tau) == 0, "the same torques");
}

/* On: the torques of the paper's law given u_d - u_lag du_d, to the rounding of that one
 * product and difference (T_TOL, relative to the torque scale); and the lag moves them. */
static void test_on_equals_the_delayed_reference(void) {
  const real lag = (real)0.0085;
  ctrl_input in, delayed;
  ctrl_output a, b, off;
  double e, moved = 0.0;
  int i;
  t_init(&c, &cp);
  t_init(&ref, &refp);
  cp.u_lag = lag;
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK && MA(ctrl_commit)(&ref, &refp) == MA_CTRL_OK,
        "commit");
  t_nominal_input(&c, &in);
  moving_reference(&in);
  delayed = in;
  for (i = 0; i < MA_NU; ++i) delayed.u_d[i] = in.u_d[i] - lag * in.du_d[i];
  CHECK(MA(ctrl_step)(&c, &in, &a) == MA_CTRL_OK, "step, lag on");
  CHECK(MA(ctrl_step)(&ref, &delayed, &b) == MA_CTRL_OK, "step, the delayed reference");
  e = t_rel_err(a.tau_pm, b.tau_pm, MA_N, 1.0);
  CHECK(e < T_TOL, "tau_pm against the delayed reference: relative error %g", e);
  e = t_rel_err(a.tau_f, b.tau_f, MA_N, 1.0);
  CHECK(e < T_TOL, "tau_f against the delayed reference: relative error %g", e);
  MA(ctrl_reset)(&ref);
  CHECK(MA(ctrl_step)(&ref, &in, &off) == MA_CTRL_OK, "step, lag off");
  for (i = 0; i < MA_N; ++i)
    moved = fmax(moved, fabs((double)a.tau_pm[i] - (double)off.tau_pm[i]));
  CHECK(moved > 1e-4, "the lag moves the torques (largest change %g N m)", moved);
}

static void test_refused(void) {
  t_init(&c, &cp);
  cp.u_lag = (real)-1e-6;
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_ERR_PERIOD, "negative refused");
  cp.u_lag = (real)NAN;
  CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_ERR_PERIOD, "NaN refused");
  cp.u_lag = (real)(MA_U_LAG_MAX_STEPS * 1.001) * cp.dt;
  CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_ERR_PERIOD, "beyond MA_U_LAG_MAX_STEPS dt refused");
  cp.u_lag = (real)MA_U_LAG_MAX_STEPS * cp.dt;
  CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_OK, "MA_U_LAG_MAX_STEPS dt accepted");
}

int main(void) {
  test_off_by_default_is_the_papers_law();
  test_on_equals_the_delayed_reference();
  test_refused();
  return t_report("test_velocity_lag");
}
