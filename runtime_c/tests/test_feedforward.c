/* test_feedforward.c: the reference acceleration in the force-controlled directions
 * (multiarm_runtime.h, "Reference acceleration in the force-controlled directions"): off (the
 * default) the force-controlled axis ignores du_d bit for bit, as the paper's law does; on, a
 * cell whose world z is force controlled takes du_d there exactly as a cell that controls every
 * object direction's motion does (the same H du_d, by the other selection); ff_force_dirs other
 * than 0 or 1 is refused at commit (MA_CTRL_ERR_SELECTION). */
#include "test_util.h"

static controller c, ref;
static ctrl_params cp, refp;

/* The object's reference acceleration, every component (the internal blocks zero: S_i = 0 is
 * force controlled in both cells compared below, and the internal motion of a rigid grasp has
 * no reference). */
static void reference_acceleration(ctrl_input *in) {
  int i;
  for (i = 0; i < 6; ++i) in->du_d[i] = (real)(0.05 * (i + 1)) * (i % 2 ? (real)-1 : (real)1);
  for (i = 6; i < MA_NU; ++i) in->du_d[i] = (real)0;
}

/* Gains that leave only the feedforward: no PD and no force terms, so with h_d = 0 tau_pm is
 * H Psi du_d plus L and tau_f is zero whatever the sensors read. */
static void only_feedforward(ctrl_params *p) {
  int i;
  for (i = 0; i < MA_NU; ++i) p->kp[i] = p->kd[i] = p->kf[i] = p->ki[i] = p->kv[i] = (real)0;
}

/* Off: the default selection (world z force controlled) with du_d along z changed gives the same
 * torques bit for bit (the paper's Psi du_d). The force terms are off: du_d also enters the
 * sensor map (the object's inertia in h_c), which they would read. */
static void test_off_ignores_the_force_direction(void) {
  ctrl_input in;
  ctrl_output a, b;
  int i;
  t_init(&c, &cp);
  CHECK(cp.ff_force_dirs == 0, "off by default");
  only_feedforward(&cp);
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK, "commit");
  t_nominal_input(&c, &in);
  reference_acceleration(&in);
  for (i = 0; i < MA_NU; ++i) in.h_d[i] = (real)0;
  CHECK(MA(ctrl_step)(&c, &in, &a) == MA_CTRL_OK, "step");
  MA(ctrl_reset)(&c);
  in.du_d[2] += (real)0.7;
  CHECK(MA(ctrl_step)(&c, &in, &b) == MA_CTRL_OK, "step with another du_d along z");
  CHECK(memcmp(a.tau, b.tau, sizeof a.tau) == 0, "z's du_d has no effect when off");
}

/* On: z force controlled with the feedforward gives the torques of the cell that controls z's
 * motion too (S_e = 1 everywhere, option off), the same H du_d; z's du_d now moves them. The
 * tolerance is the rounding of Psi's rotations through R_e = I on the two paths. */
static void test_on_equals_full_motion_selection(void) {
  ctrl_input in;
  ctrl_output a, b, d;
  double e, moved = 0.0;
  int i;
  t_init(&c, &cp);
  t_init(&ref, &refp);
  only_feedforward(&cp);
  only_feedforward(&refp);
  cp.ff_force_dirs = 1;
  for (i = 0; i < 6; ++i) refp.s_e[i] = 1;
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK && MA(ctrl_commit)(&ref, &refp) == MA_CTRL_OK,
        "commit");
  t_nominal_input(&c, &in);
  reference_acceleration(&in);
  for (i = 0; i < MA_NU; ++i) in.h_d[i] = (real)0;
  CHECK(MA(ctrl_step)(&c, &in, &a) == MA_CTRL_OK, "step, z force controlled, on");
  CHECK(MA(ctrl_step)(&ref, &in, &b) == MA_CTRL_OK, "step, every motion controlled");
  e = t_rel_err(a.tau_pm, b.tau_pm, MA_N, 1.0);
  CHECK(e < T_TOL, "tau_pm against the full motion selection: relative error %g", e);
  CHECK(t_all_zero(a.tau_f, MA_N), "no force term");
  MA(ctrl_reset)(&c);
  in.du_d[2] += (real)0.7;
  CHECK(MA(ctrl_step)(&c, &in, &d) == MA_CTRL_OK, "step with another du_d along z");
  for (i = 0; i < MA_N; ++i) moved = fmax(moved, fabs((double)d.tau_pm[i] - (double)a.tau_pm[i]));
  CHECK(moved > 1e-3, "z's du_d moves the torques when on (largest change %g N m)", moved);
}

static void test_refused(void) {
  t_init(&c, &cp);
  cp.ff_force_dirs = 2;
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_ERR_SELECTION, "2 refused");
  cp.ff_force_dirs = -1;
  CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_ERR_SELECTION, "-1 refused");
  cp.ff_force_dirs = 1;
  CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_OK, "1 accepted");
}

int main(void) {
  test_off_ignores_the_force_direction();
  test_on_equals_full_motion_selection();
  test_refused();
  return t_report("test_feedforward");
}
