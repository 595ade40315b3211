/* test_nullspace.c: the null-space posture term (ns_kp, ns_kd, ns_home; see the header).
 *   - defaults: off, ns_home inside the joint range, valid;
 *   - gain 0 is the law with sigma = 0 bit for bit: tau_pm and tau_f equal those of a controller
 *     with the defaults (ns_home moved makes no difference), tau = tau_pm + tau_f;
 *   - gains on: tau_f unchanged bit for bit; tau_pm changes by the generated control's (or
 *     control_dls's on a damped step) response to sigma = -K (theta - home) - D dtheta alone,
 *     control(terms, sigma, 0, 0) - control(terms, 0, 0, 0) (linear in sigma, so up to the
 *     rounding of the one inverse dynamics both share: T_TOL of the torque scale); a change
 *     exactly when an arm has more than six joints (six-joint arms have no null space);
 *   - validation: negative or non-finite gains, a non-finite ns_home, ns_home outside
 *     [q_min, q_max] where the gains are on. */
#include "test_util.h"

static controller c, c0;
static ctrl_params cp, c0p;
static ctrl_input in;
static ctrl_output out, out0;

static int bits_equal(const real *a, const real *b, int n) {
  return memcmp(a, b, (size_t)n * sizeof *a) == 0;
}

static double max_abs(const real *x, int n) {
  double m = 0.0;
  int i;
  for (i = 0; i < n; ++i)
    if (fabs((double)x[i]) > m) m = fabs((double)x[i]);
  return m;
}

static int redundant_arm(void) {
  static const int joints[MA_R] = MA_DIM(ARM_JOINTS);
  int k;
  for (k = 0; k < MA_R; ++k)
    if (joints[k] > 6) return 1;
  return 0;
}

/* tau_pm of the generated control (damped or not) at x_p = x_f = 0 on the step terms left by
 * the last step. */
static void control_tau_pm(controller *ctrl, const real *sigma, int damped, real *tau_pm) {
  static const real zeros[MA_NU] = {0};
  if (damped)
    MA(control_dls)(ctrl->scratch->terms, sigma, zeros, zeros, &ctrl->active.damping, ctrl->active.payload, tau_pm,
                    NULL, &ctrl->scratch->work);
  else
    MA(control)(ctrl->scratch->terms, sigma, zeros, zeros, ctrl->active.payload, tau_pm, NULL, &ctrl->scratch->work);
}

static void init_pair(void) {
  int i;
  t_init(&c, &cp);
  t_init(&c0, &c0p);
  for (i = 0; i < MA_N; ++i) cp.tau_max[i] = c0p.tau_max[i] = (real)1e6; /* no saturation */
  t_nominal_input(&c, &in);
}

static void test_defaults(void) {
  int i;
  t_init(&c, &cp);
  for (i = 0; i < MA_N; ++i) {
    CHECK(cp.ns_kp[i] == (real)0 && cp.ns_kd[i] == (real)0, "off by default, joint %d", i);
    CHECK(cp.ns_home[i] >= cp.q_min[i] && cp.ns_home[i] <= cp.q_max[i], "home in range, joint %d", i);
  }
  CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_OK, "defaults validate");
}

static void test_gain_zero_is_sigma_zero(int damped) {
  int i, rc;
  init_pair();
  if (damped) cp.manipulability_min = c0p.manipulability_min = (real)1e9;
  for (i = 0; i < MA_N; ++i) cp.ns_home[i] = in.theta[i] + (real)0.2; /* irrelevant at gain 0 */
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK && MA(ctrl_commit)(&c0, &c0p) == MA_CTRL_OK, "commit");
  rc = MA(ctrl_step)(&c, &in, &out);
  CHECK(rc == MA_CTRL_OK, "step rc %d", rc);
  CHECK(((out.status & MA_CTRL_DAMPED) != 0) == damped, "damped flag %u", out.status);
  rc = MA(ctrl_step)(&c0, &in, &out0);
  CHECK(rc == MA_CTRL_OK, "default step rc %d", rc);
  CHECK(bits_equal(out.tau_pm, out0.tau_pm, MA_N) && bits_equal(out.tau_f, out0.tau_f, MA_N),
        "gain 0: the torques of sigma = 0 bit for bit (damped %d)", damped);
  for (i = 0; i < MA_N; ++i)
    CHECK(out.tau[i] == out.tau_pm[i] + out.tau_f[i], "tau = sum, joint %d", i);
}

static void test_gain_on(int damped) {
  static const real zeros[MA_N] = {0};
  real sigma[MA_N], with[MA_N], without[MA_N], change[MA_N], want[MA_N];
  int i, rc;
  init_pair();
  if (damped) cp.manipulability_min = c0p.manipulability_min = (real)1e9;
  for (i = 0; i < MA_N; ++i) {
    cp.ns_kp[i] = (real)25;
    cp.ns_kd[i] = (real)(5 + i % 3);
    cp.ns_home[i] = in.theta[i] + (real)0.05 * (real)((i % 5) - 2);
    sigma[i] = -cp.ns_kp[i] * (in.theta[i] - cp.ns_home[i]) - cp.ns_kd[i] * in.dtheta[i];
  }
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK, "gains on validate");
  CHECK(MA(ctrl_commit)(&c0, &c0p) == MA_CTRL_OK, "the gain-0 controller commits");
  CHECK(c.posture_on == 1 && c0.posture_on == 0, "the commit sets posture_on from the gains");
  rc = MA(ctrl_step)(&c, &in, &out);
  CHECK(rc == MA_CTRL_OK, "step rc %d", rc);
  rc = MA(ctrl_step)(&c0, &in, &out0);
  CHECK(rc == MA_CTRL_OK, "gain-0 step rc %d", rc);
  CHECK(bits_equal(out.tau_f, out0.tau_f, MA_N), "the term leaves tau_f alone (damped %d)",
        damped);
  control_tau_pm(&c, sigma, damped, with);
  control_tau_pm(&c, zeros, damped, without);
  for (i = 0; i < MA_N; ++i) {
    change[i] = out.tau_pm[i] - out0.tau_pm[i];
    want[i] = with[i] - without[i];
  }
  CHECK(t_rel_err(change, want, MA_N, max_abs(out.tau_pm, MA_N)) < T_TOL,
        "tau_pm moves by control's response to the posture sigma (damped %d, err %g)", damped,
        t_rel_err(change, want, MA_N, max_abs(out.tau_pm, MA_N)));
  if (redundant_arm())
    CHECK(!bits_equal(out.tau_pm, out0.tau_pm, MA_N), "a redundant arm's tau_pm changes");
  else
    CHECK(bits_equal(out.tau_pm, out0.tau_pm, MA_N), "six-joint arms: no null space, no change");
}

static void test_validation(void) {
  const real bad[3] = {(real)-1, (real)NAN, (real)INFINITY};
  int b, j;
  for (b = 0; b < 3; ++b) {
    for (j = 0; j < MA_N; j += MA_N - 1) {
      t_init(&c, &cp);
      cp.ns_kp[j] = bad[b];
      CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_ERR_GAIN, "bad ns_kp");
      t_init(&c, &cp);
      cp.ns_kd[j] = bad[b];
      CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_ERR_GAIN, "bad ns_kd");
    }
  }
  t_init(&c, &cp);
  cp.ns_home[0] = (real)NAN;
  CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_ERR_LIMIT, "ns_home NaN");
  t_init(&c, &cp);
  cp.ns_home[MA_N - 1] = cp.q_max[MA_N - 1] + (real)1;
  CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_OK, "ns_home out of range, term off: valid");
  cp.ns_kd[MA_N - 1] = (real)1;
  CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_ERR_LIMIT, "ns_home out of range, term on");
}

int main(void) {
  test_defaults();
  test_gain_zero_is_sigma_zero(0);
  test_gain_zero_is_sigma_zero(1);
  test_gain_on(0);
  test_gain_on(1);
  test_validation();
  return t_report("test_nullspace");
}
