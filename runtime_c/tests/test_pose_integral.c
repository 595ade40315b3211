/* test_pose_integral.c: the pose integral (multiarm_runtime.h, "Pose integral"): off (the
 * default, and ki_z = 0 with its clamp changed) gives the torques of before bit for bit; on,
 * one step with ki_z = K_p / dt from a zero integral is the step of 2 K_p (the integral holds
 * dt Psi e_z, so K_iz I_z = K_p Psi e_z); the integral takes only the position-controlled
 * directions (a force-controlled axis never winds it up), is clamped (flag set), frozen while
 * the last output saturated (flag set) and cleared by ctrl_reset; every bad parameter is
 * refused at commit (MA_CTRL_ERR_POSE_INTEGRAL). */
#include "test_util.h"

static controller c, ref;
static ctrl_params cp, refp;

/* Off: ki_z 0 with another clamp gives the default controller's torques bit for bit, and the
 * integral stays zero. */
static void test_off_unchanged(void) {
  ctrl_input in;
  ctrl_output a, b;
  int k, i;
  t_init(&c, &cp);
  t_init(&ref, &refp);
  for (i = 0; i < MA_NU; ++i) cp.z_integral_max[i] = (real)3.0;
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK && MA(ctrl_commit)(&ref, &refp) == MA_CTRL_OK, "commit");
  CHECK(c.z_integral_on == 0, "off after init");
  t_nominal_input(&c, &in);
  for (k = 0; k < 20; ++k) {
    CHECK(MA(ctrl_step)(&ref, &in, &a) == MA_CTRL_OK, "default step %d", k);
    CHECK(MA(ctrl_step)(&c, &in, &b) == MA_CTRL_OK, "ki_z 0 step %d", k);
    CHECK(memcmp(a.tau, b.tau, sizeof a.tau) == 0, "bit for bit at step %d", k);
  }
  CHECK(t_all_zero(c.z_integral, MA_NU), "the integral stays zero when off");
}

/* On: from a zero integral, K_iz = K_p / dt adds dt K_iz Psi e_z = K_p Psi e_z, so the first
 * step's torques are those of K_p doubled (the same law on another path: the tolerance is the
 * rounding of the two sums). */
static void test_first_step_is_doubled_kp(void) {
  ctrl_input in;
  ctrl_output a, b;
  double e;
  int i;
  t_init(&c, &cp);
  t_init(&ref, &refp);
  for (i = 0; i < MA_NU; ++i) {
    cp.ki_z[i] = cp.kp[i] / cp.dt;
    refp.kp[i] = (real)2.0 * cp.kp[i];
  }
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK && MA(ctrl_commit)(&ref, &refp) == MA_CTRL_OK, "commit on");
  CHECK(c.z_integral_on == 1, "on after commit");
  t_nominal_input(&c, &in);
  CHECK(MA(ctrl_step)(&c, &in, &a) == MA_CTRL_OK, "step with the integral");
  CHECK(MA(ctrl_step)(&ref, &in, &b) == MA_CTRL_OK, "step of 2 K_p");
  e = t_rel_err(a.tau_pm, b.tau_pm, MA_N, 1.0);
  CHECK(e < T_TOL, "tau_pm against 2 K_p: relative error %g", e);
  e = t_rel_err(a.tau, b.tau, MA_N, 1.0);
  CHECK(e < T_TOL, "tau against 2 K_p: relative error %g", e);
}

/* The integral of Psi e_z: a constant error of 0.01 on every component (t_nominal_input), the
 * default selection (world z force controlled, R_e = I): after k steps the translational x and
 * y hold k dt 0.01, z stays exactly zero, the internal blocks (S_i = 0) too. */
static void test_selected_directions(void) {
  ctrl_input in;
  ctrl_output out;
  const int steps = 25;
  int k, i;
  t_init(&c, &cp);
  for (i = 0; i < MA_NU; ++i) cp.ki_z[i] = (real)1.0; /* small: the loop is not closed here */
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK, "commit");
  t_nominal_input(&c, &in);
  for (k = 0; k < steps; ++k) CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_OK, "step %d", k);
  for (i = 0; i < 2; ++i)
    CHECK(fabs((double)c.z_integral[i] - steps * (double)cp.dt * 0.01) < 1e-4 * steps * 0.007 * 0.01
              + (sizeof(real) == 4 ? 1e-8 : 1e-15),
          "x, y: %g after %d steps", (double)c.z_integral[i], steps);
  CHECK(c.z_integral[2] == (real)0.0, "the force-controlled z never winds up: %g",
        (double)c.z_integral[2]);
  CHECK(t_all_zero(c.z_integral + 6, MA_NU - 6), "the internal blocks (S_i = 0) stay zero");
  CHECK(!(out.status & MA_CTRL_INTEGRAL_CLAMPED), "not clamped");
}

/* Clamped at z_integral_max (flag), frozen while saturated (flag), cleared by ctrl_reset. */
static void test_clamp_freeze_reset(void) {
  ctrl_input in;
  ctrl_output out;
  real held[MA_NU];
  int k, i;
  t_init(&c, &cp);
  for (i = 0; i < MA_NU; ++i) {
    cp.ki_z[i] = (real)1.0;
    cp.z_integral_max[i] = (real)2e-4;
  }
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK, "commit");
  t_nominal_input(&c, &in);
  for (k = 0; k < 10; ++k) CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_OK, "step %d", k);
  CHECK(out.status & MA_CTRL_INTEGRAL_CLAMPED, "clamped flag");
  for (i = 0; i < MA_NU; ++i)
    CHECK(fabs((double)c.z_integral[i]) <= 2e-4 * (1.0 + 1e-6), "|I_z[%d]| %g within the clamp",
          i, (double)c.z_integral[i]);
  /* saturate: the next step integrates (saturated_last 0), the one after is frozen */
  t_init(&c, &cp);
  for (i = 0; i < MA_NU; ++i) cp.ki_z[i] = (real)1.0;
  for (i = 0; i < MA_N; ++i) cp.tau_max[i] = (real)1e-3;
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK, "commit saturating");
  CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_OK, "first step");
  CHECK(out.status & MA_CTRL_SATURATED, "the output saturates");
  for (i = 0; i < MA_NU; ++i) held[i] = c.z_integral[i];
  CHECK(!t_all_zero(held, MA_NU), "the first step integrated");
  CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_OK, "second step");
  CHECK(out.status & MA_CTRL_INTEGRAL_FROZEN, "frozen flag");
  CHECK(memcmp(held, c.z_integral, sizeof held) == 0, "frozen while saturated");
  MA(ctrl_reset)(&c);
  CHECK(t_all_zero(c.z_integral, MA_NU), "reset clears the pose integral");
}

static void test_bad_parameters(void) {
  const double dt = 0.007, limit = 4.0 / (dt * dt * dt);
  const double bad_gain[] = {-1.0, (double)NAN, (double)INFINITY, 1.01 * limit};
  const double bad_max[] = {0.0, -1.0, (double)NAN, 2e6};
  size_t k;
  for (k = 0; k < sizeof bad_gain / sizeof bad_gain[0]; ++k) {
    t_init(&c, &cp);
    cp.ki_z[3] = (real)bad_gain[k];
    CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_ERR_POSE_INTEGRAL, "ki_z %g refused", bad_gain[k]);
    CHECK(c.committed != MA_CTRL_COMMITTED, "and not committed");
  }
  t_init(&c, &cp);
  cp.ki_z[0] = (real)(0.99 * limit);
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK, "ki_z just below the bound accepted");
  for (k = 0; k < sizeof bad_max / sizeof bad_max[0]; ++k) {
    t_init(&c, &cp);
    cp.z_integral_max[1] = (real)bad_max[k];
    CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_ERR_POSE_INTEGRAL, "z_integral_max %g refused",
          bad_max[k]);
  }
}

int main(void) {
  test_off_unchanged();
  test_first_step_is_doubled_kp();
  test_selected_directions();
  test_clamp_freeze_reset();
  test_bad_parameters();
  return t_report("test_pose_integral");
}
