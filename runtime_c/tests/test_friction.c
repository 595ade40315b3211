/* test_friction.c: the friction compensation (tau_fr at J^+ u_d, validated parameters, the
 * split step refusing it) and the friction identification (ctrl_friction_begin / _add / _end)
 * on recorded vectors: exact for noiseless data, within a bound with noise, the prior's
 * asymmetry kept, and every refusal (one direction, too few samples, a constant speed, a
 * negative or impossible friction), with nothing written on a refusal. */
#include "test_util.h"

static controller c;
static ctrl_params cp;
static MA(work) w2; /* Jpinv: a function the runtime does not call */

/* A deterministic uniform draw in [-1, 1] (test code: an LCG, no stdlib rand). */
static double t_uniform(unsigned long *s) {
  *s = *s * 6364136223846793005ul + 1442695040888963407ul;
  return (double)((*s >> 11) & 0xfffffffful) / 2147483647.5 - 1.0;
}

/* The model friction every test draws from: joint i gets b_i, c_i (a fraction of its torque
 * limit, so the plausibility bound holds) and an offset d_i. */
static void truth(int i, real *b, real *cm, real *d) {
  const real lim = cp.tau_max[i];
  *b = (real)0.02 * lim * (real)(1 + i % 3);
  *cm = (real)0.05 * lim * (real)(1 + i % 4);
  *d = (real)0.01 * lim * (real)((i % 5) - 2);
}

/* Feeds `count` samples of v_i(k) = amp sin(...) (each joint its own frequency, both signs,
 * a range of speeds), y = b v + c tanh(v / w) + d (+ noise of amplitude `noise`). */
static void feed(int count, real amp, double noise, int one_sided) {
  unsigned long s = 12345ul;
  int k, i;
  for (k = 0; k < count; ++k) {
    real v[MA_N], y[MA_N];
    for (i = 0; i < MA_N; ++i) {
      real b, cm, d;
      truth(i, &b, &cm, &d);
      v[i] = amp * (real)sin(0.013 * (double)k * (double)(i + 1) + 0.3 * (double)i);
      if (one_sided) v[i] = (real)fabs((double)v[i]);
      y[i] = b * v[i] + cm * (real)tanh((double)(v[i] / cp.fr_width)) + d +
             (real)(noise * t_uniform(&s));
    }
    CHECK(MA(ctrl_friction_add)(&c, v, y) == MA_CTRL_OK, "sample %d refused", k);
  }
}

static void test_exact_and_prior_asymmetry(void) {
  MA(friction_estimate) e;
  ctrl_params got;
  int i;
  t_init(&c, &cp);
  /* the prior: c+ = 3, c- = -1 on every joint (asymmetry a = 0.5) */
  for (i = 0; i < MA_N; ++i) {
    cp.fr_coulomb_pos[i] = (real)3.0;
    cp.fr_coulomb_neg[i] = (real)-1.0;
  }
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK, "prior valid");
  CHECK(MA(ctrl_friction_begin)(&c, &t_friction, (real)0.1) == MA_CTRL_OK, "begin");
  feed(3000, (real)1.0, 0.0, 0);
  CHECK(MA(ctrl_friction_end)(&c, &e) == MA_CTRL_OK, "noiseless fit accepted (joint %d)",
        e.joint);
  MA(ctrl_params_get)(&c, &got);
  CHECK(e.joint == -1, "no joint refused: %d", e.joint);
  for (i = 0; i < MA_N; ++i) CHECK(e.accepted[i] == 1, "accepted [%d]", i);
  for (i = 0; i < MA_N; ++i) {
    real b, cm, d;
    const double tol = 1e3 * T_TOL; /* the normal equations square the data's rounding */
    truth(i, &b, &cm, &d);
    CHECK(fabs((double)(e.viscous[i] - b)) <= tol * (double)cp.tau_max[i], "b[%d] %g vs %g", i,
          (double)e.viscous[i], (double)b);
    CHECK(fabs((double)(e.coulomb_pos[i] - (real)1.5 * cm)) <= tol * (double)cp.tau_max[i],
          "c+[%d] %g vs %g", i, (double)e.coulomb_pos[i], 1.5 * (double)cm);
    CHECK(fabs((double)(e.coulomb_neg[i] + (real)0.5 * cm)) <= tol * (double)cp.tau_max[i],
          "c-[%d] %g vs %g", i, (double)e.coulomb_neg[i], -0.5 * (double)cm);
    CHECK(fabs((double)(e.offset[i] - d)) <= tol * (double)cp.tau_max[i], "d[%d]", i);
    CHECK(got.fr_viscous[i] == e.viscous[i] && got.fr_coulomb_pos[i] == e.coulomb_pos[i] &&
              got.fr_coulomb_neg[i] == e.coulomb_neg[i],
          "ctrl_params_get returns them [%d]", i);
    CHECK(cp.fr_coulomb_pos[i] == (real)3.0, "the caller's parameters untouched [%d]", i);
    CHECK(c.active.fr_viscous[i] == e.viscous[i] &&
              c.active.fr_coulomb_pos[i] == e.coulomb_pos[i] &&
              c.active.fr_coulomb_neg[i] == e.coulomb_neg[i],
          "and committed [%d]", i);
    CHECK(e.samples_pos[i] >= MA_FRICTION_SAMPLES_MIN && e.samples_neg[i] >= MA_FRICTION_SAMPLES_MIN,
          "samples [%d]", i);
    CHECK((double)e.condition[i] >= 1.0 && (double)e.condition[i] <= MA_FRICTION_COND_MAX,
          "condition [%d]", i);
  }
  CHECK(MA(ctrl_validate)(&got) == MA_CTRL_OK, "estimate valid");
  CHECK(c.committed == MA_CTRL_COMMITTED, "the controller stays committed");
  CHECK(c.fid == NULL, "identification ended");
}

static void test_noise_bound(void) {
  MA(friction_estimate) e;
  int i;
  const double noise = 0.5; /* N m, uniform: sigma = 0.29 */
  t_init(&c, &cp);
  CHECK(MA(ctrl_friction_begin)(&c, &t_friction, (real)0.1) == MA_CTRL_OK, "begin");
  feed(3000, (real)1.0, noise, 0);
  CHECK(MA(ctrl_friction_end)(&c, &e) == MA_CTRL_OK, "noisy fit accepted (joint %d)", e.joint);
  for (i = 0; i < MA_N; ++i) {
    real b, cm, d;
    truth(i, &b, &cm, &d);
    /* an unbiased fit: within 5 of its own standard errors, which are small */
    CHECK(fabs((double)(e.viscous[i] - b)) <= 5.0 * (double)e.std_viscous[i], "b[%d] %g vs %g (se %g)",
          i, (double)e.viscous[i], (double)b, (double)e.std_viscous[i]);
    CHECK(fabs((double)(e.coulomb_pos[i] - cm)) <= 5.0 * (double)e.std_coulomb[i],
          "c[%d] %g vs %g (se %g)", i, (double)e.coulomb_pos[i], (double)cm,
          (double)e.std_coulomb[i]);
    CHECK((double)e.std_coulomb[i] < 0.05 && (double)e.std_viscous[i] < 0.05, "small errors [%d]", i);
    CHECK(fabs((double)e.residual[i] - noise / sqrt(3.0)) < 0.05, "residual [%d] %g", i,
          (double)e.residual[i]);
  }
}

/* At a 1 ms period the samples are the means of 7-sample windows (MA_FRICTION_WINDOW 7 ms):
 * noiseless data is still fitted exactly (the model holds the windows' means of v, tanh(v / w)
 * and y as it holds each sample); at 7 ms a window is one sample, as before the windows. (What
 * the window is for, the observer's differenced velocity, is the closed-loop test's:
 * tests/test_calibration_loop.py.) */
static void test_window_at_1_ms(void) {
  MA(friction_estimate) e;
  int i;
  const double tol = 1e3 * T_TOL;
  t_init(&c, &cp);
  cp.dt = (real)0.001;
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK, "1 ms commits");
  CHECK(MA(ctrl_friction_begin)(&c, &t_friction, (real)0.1) == MA_CTRL_OK, "begin");
  CHECK(t_friction.win_len == 7, "window of %d samples at 1 ms", t_friction.win_len);
  feed(21000, (real)1.0, 0.0, 0);
  CHECK(MA(ctrl_friction_end)(&c, &e) == MA_CTRL_OK, "noiseless windows accepted (joint %d)",
        e.joint);
  for (i = 0; i < MA_N; ++i) {
    real b, cm, d;
    truth(i, &b, &cm, &d);
    CHECK(e.samples_pos[i] + e.samples_neg[i] <= 3000, "windows, not samples [%d]: %d", i,
          e.samples_pos[i] + e.samples_neg[i]);
    CHECK(fabs((double)(e.viscous[i] - b)) <= tol * (double)cp.tau_max[i], "b[%d]", i);
    CHECK(fabs((double)(e.coulomb_pos[i] - cm)) <= tol * (double)cp.tau_max[i], "c[%d]", i);
    CHECK(fabs((double)(e.offset[i] - d)) <= tol * (double)cp.tau_max[i], "d[%d]", i);
  }
  /* 7 ms: one sample per window, as before the windows */
  t_init(&c, &cp);
  CHECK(MA(ctrl_friction_begin)(&c, &t_friction, (real)0.1) == MA_CTRL_OK &&
            t_friction.win_len == 1,
        "7 ms: windows of one sample");
  MA(ctrl_friction_end)(&c, NULL);
}

/* The data must show the prior wrong before it is replaced: with the prior at the truth plus a
 * small offset (within the noise's standard errors) the prior is kept and nothing is written;
 * with it far off, the estimate is written. */
static void test_prior_kept_within_the_noise(void) {
  MA(friction_estimate) e;
  int i;
  const double noise = 0.5;
  t_init(&c, &cp);
  for (i = 0; i < MA_N; ++i) {
    real b, cm, d;
    truth(i, &b, &cm, &d);
    cp.fr_viscous[i] = b + (real)0.002; /* about 0.3 of the fit's standard errors (0.006-0.008) */
    cp.fr_coulomb_pos[i] = cm + (real)0.002;
    cp.fr_coulomb_neg[i] = -cm - (real)0.002;
  }
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK, "prior near the truth valid");
  CHECK(MA(ctrl_friction_begin)(&c, &t_friction, (real)0.1) == MA_CTRL_OK, "begin");
  feed(3000, (real)1.0, noise, 0);
  CHECK(MA(ctrl_friction_end)(&c, &e) == MA_CTRL_OK, "fit accepted (joint %d)", e.joint);
  for (i = 0; i < MA_N; ++i) {
    real b, cm, d;
    truth(i, &b, &cm, &d);
    CHECK(e.accepted[i] && e.kept[i], "joint %d: within the noise of the prior, kept", i);
    CHECK(c.active.fr_viscous[i] == b + (real)0.002 && cp.fr_viscous[i] == b + (real)0.002 &&
              c.active.fr_coulomb_pos[i] == cm + (real)0.002 &&
              c.active.fr_coulomb_neg[i] == -cm - (real)0.002,
          "joint %d: the prior unchanged", i);
  }
  /* far from the prior (the description's): written, none kept (test_noise_bound's data) */
  t_init(&c, &cp);
  CHECK(MA(ctrl_friction_begin)(&c, &t_friction, (real)0.1) == MA_CTRL_OK, "begin");
  feed(3000, (real)1.0, noise, 0);
  CHECK(MA(ctrl_friction_end)(&c, &e) == MA_CTRL_OK, "fit accepted (joint %d)", e.joint);
  for (i = 0; i < MA_N; ++i)
    CHECK(!e.kept[i] && c.active.fr_viscous[i] == e.viscous[i], "joint %d: written", i);
}

/* A refusal leaves the parameters as they were and names the joint. */
static void check_refused(const char *what, int joint_expected) {
  MA(friction_estimate) e;
  real before[MA_N];
  int i;
  for (i = 0; i < MA_N; ++i) before[i] = c.active.fr_viscous[i];
  CHECK(MA(ctrl_friction_end)(&c, &e) == MA_CTRL_ERR_FRICTION, "%s: refused", what);
  CHECK(joint_expected < 0 ? e.joint >= 0 : e.joint == joint_expected, "%s: joint %d", what,
        e.joint);
  CHECK(e.joint < 0 || !e.accepted[e.joint], "%s: the refused joint is not accepted", what);
  for (i = 0; i < MA_N; ++i)
    CHECK(c.active.fr_viscous[i] == before[i], "%s: unchanged [%d]", what, i);
  CHECK(c.fid == NULL, "%s: ended", what);
}

static void test_refusals(void) {
  real v[MA_N], y[MA_N], nan_ = (real)NAN;
  int i, k;
  t_init(&c, &cp);
  for (i = 0; i < MA_N; ++i) cp.fr_viscous[i] = (real)0.125;
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK, "a viscous prior");
  /* one direction only: the offset and the Coulomb level cannot be told apart */
  MA(ctrl_friction_begin)(&c, &t_friction, (real)0.1);
  feed(3000, (real)1.0, 0.0, 1);
  check_refused("one direction", 0);
  /* one joint moved one way only: that joint refused, the others accepted, nothing written */
  {
    MA(friction_estimate) e;
    MA(ctrl_friction_begin)(&c, &t_friction, (real)0.1);
    for (k = 0; k < 3000; ++k) {
      for (i = 0; i < MA_N; ++i) {
        v[i] = (real)sin(0.013 * (double)k * (double)(i + 1));
        if (i == 1) v[i] = (real)fabs((double)v[i]);
        y[i] = (real)0.5 * v[i] + (real)tanh((double)(v[i] / cp.fr_width));
      }
      MA(ctrl_friction_add)(&c, v, y);
    }
    CHECK(MA(ctrl_friction_end)(&c, &e) == MA_CTRL_ERR_FRICTION, "one joint one way: refused");
    CHECK(e.joint == 1 && !e.accepted[1], "joint 1 named: %d", e.joint);
    for (i = 0; i < MA_N; ++i)
      if (i != 1)
        CHECK(e.accepted[i] && fabs((double)e.viscous[i] - 0.5) < 100.0 * T_TOL, "joint %d accepted", i);
    for (i = 0; i < MA_N; ++i)
      CHECK(c.active.fr_viscous[i] == (real)0.125, "nothing written [%d]", i);
  }
  /* too few samples */
  MA(ctrl_friction_begin)(&c, &t_friction, (real)0.1);
  feed(60, (real)1.0, 0.0, 0);
  check_refused("few samples", -1);
  /* all samples below speed_min */
  MA(ctrl_friction_begin)(&c, &t_friction, (real)0.1);
  feed(3000, (real)0.05, 0.0, 0);
  check_refused("below speed_min", 0);
  /* +-1 rad/s only: v and tanh(v / w) are proportional (b and c not separable) */
  MA(ctrl_friction_begin)(&c, &t_friction, (real)0.1);
  for (k = 0; k < 400; ++k) {
    for (i = 0; i < MA_N; ++i) {
      v[i] = (k % 2) ? (real)1.0 : (real)-1.0;
      y[i] = (real)2.0 * v[i];
    }
    MA(ctrl_friction_add)(&c, v, y);
  }
  check_refused("one speed", 0);
  /* friction that pushes (negative): beyond the noise */
  MA(ctrl_friction_begin)(&c, &t_friction, (real)0.1);
  for (k = 0; k < 3000; ++k) {
    for (i = 0; i < MA_N; ++i) {
      v[i] = (real)sin(0.013 * (double)k * (double)(i + 1));
      y[i] = (real)-3.0 * v[i];
    }
    MA(ctrl_friction_add)(&c, v, y);
  }
  check_refused("negative viscous", 0);
  /* a Coulomb level beyond the joint's torque limit */
  MA(ctrl_friction_begin)(&c, &t_friction, (real)0.1);
  for (k = 0; k < 3000; ++k) {
    for (i = 0; i < MA_N; ++i) {
      v[i] = (real)sin(0.013 * (double)k * (double)(i + 1));
      y[i] = (real)2.0 * cp.tau_max[i] * (real)tanh((double)(v[i] / cp.fr_width));
    }
    MA(ctrl_friction_add)(&c, v, y);
  }
  check_refused("beyond tau_max", 0);
  /* not begun, bad arguments, a non-finite sample */
  CHECK(MA(ctrl_friction_end)(&c, NULL) == MA_CTRL_ERR_FRICTION, "end without begin");
  CHECK(MA(ctrl_friction_add)(&c, v, y) == MA_CTRL_ERR_FRICTION, "add without begin");
  CHECK(MA(ctrl_friction_begin)(&c, &t_friction, (real)-1.0) == MA_CTRL_ERR_FRICTION, "negative speed_min");
  CHECK(MA(ctrl_friction_begin)(&c, &t_friction, nan_) == MA_CTRL_ERR_FRICTION, "NaN speed_min");
  MA(ctrl_friction_begin)(&c, &t_friction, (real)0.1);
  v[0] = nan_;
  CHECK(MA(ctrl_friction_add)(&c, v, y) == MA_CTRL_ERR_FRICTION, "NaN sample");
  CHECK(MA(ctrl_friction_add)(NULL, v, y) == MA_CTRL_ERR_NULL, "NULL controller");
  CHECK(MA(ctrl_friction_add)(&c, NULL, y) == MA_CTRL_ERR_NULL, "NULL v");
  CHECK(MA(ctrl_friction_end)(NULL, NULL) == MA_CTRL_ERR_NULL, "NULL end");
  MA(ctrl_friction_end)(&c, NULL);
}

static void test_parameters_validated(void) {
  t_init(&c, &cp);
  CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_OK, "defaults valid (compensation off)");
  cp.fr_viscous[0] = (real)-0.1;
  CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_ERR_FRICTION, "negative viscous");
  cp.fr_viscous[0] = (real)0.0;
  cp.fr_coulomb_pos[0] = (real)2.0 * cp.tau_max[0];
  CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_ERR_FRICTION, "Coulomb beyond tau_max");
  cp.fr_coulomb_pos[0] = (real)0.0;
  cp.fr_coulomb_neg[0] = (real)1.0;
  CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_ERR_FRICTION, "positive c-");
  cp.fr_coulomb_neg[0] = (real)0.0;
  cp.fr_width = (real)0.0;
  CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_ERR_FRICTION, "zero width");
  cp.fr_width = (real)NAN;
  CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_ERR_FRICTION, "NaN width");
}

/* ctrl_step: tau_fr is the law at v = J^+ u_d (against the generated Jpinv from theta; the step
 * forms it from its terms, the generated velocity), and enters tau; at rest
 * (u_d = 0) it is zero; the observer's history holds tau - tau_fr. */
static void test_compensation(void) {
  ctrl_input in;
  ctrl_output out, off;
  real jp[MA_N * MA_NU], v[MA_N];
  int i, j;
  t_init(&c, &cp);
  MA(ctrl_commit)(&c, &cp);
  t_nominal_input(&c, &in);
  for (i = 0; i < MA_NU; ++i) in.u_d[i] = (real)0.05 * (real)((i % 3) - 1);
  CHECK(MA(ctrl_step)(&c, &in, &off) == MA_CTRL_OK, "step, compensation off");
  MA(ctrl_reset)(&c);
  for (i = 0; i < MA_N; ++i) {
    cp.fr_viscous[i] = (real)(0.5 + 0.1 * i);
    cp.fr_coulomb_pos[i] = (real)(1.0 + 0.2 * i);
    cp.fr_coulomb_neg[i] = (real)(-0.8 - 0.1 * i);
  }
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK, "parameters valid");
  CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_OK, "step");
  MA(Jpinv)(in.theta, jp, &w2);
  for (i = 0; i < MA_N; ++i) {
    double acc = 0.0, expect;
    for (j = 0; j < MA_NU; ++j) acc += (double)jp[i + MA_N * j] * (double)in.u_d[j];
    v[i] = (real)acc;
    expect = (double)cp.fr_viscous[i] * acc +
             (acc > 0 ? (double)cp.fr_coulomb_pos[i] * tanh(acc / (double)cp.fr_width)
                      : -(double)cp.fr_coulomb_neg[i] * tanh(acc / (double)cp.fr_width));
    CHECK(fabs((double)out.tau_fr[i] - expect) <= 10.0 * T_TOL * (1.0 + fabs(expect)),
          "tau_fr[%d] %g vs %g", i, (double)out.tau_fr[i], expect);
    CHECK(fabs((double)(out.tau[i] - off.tau[i] - out.tau_fr[i])) <= 10.0 * T_TOL * (1.0 + fabs(expect)),
          "tau carries tau_fr [%d]", i);
    CHECK(c.dob_tau_sent[c.dob_head][i] == out.tau[i] - out.tau_fr[i] &&
              c.dob_fr_sent[c.dob_head][i] == out.tau_fr[i],
          "observer history [%d]", i);
    CHECK(c.fr_dtheta_d_prev[i] == v[i] || fabs((double)(c.fr_dtheta_d_prev[i] - v[i])) < 10.0 * T_TOL,
          "reference velocity kept [%d]", i);
  }
  for (i = 0; i < MA_NU; ++i) in.u_d[i] = (real)0.0;
  MA(ctrl_step)(&c, &in, &out);
  CHECK(t_all_zero(out.tau_fr, MA_N), "no compensation at rest");
}

/* The split step does not compensate friction: a board with it set faults (PARAMS). */
/* The step reads a flag, not the coefficients: set by a commit and by an accepted fit. */
static void test_compensation_flag(void) {
  MA(friction_estimate) e;
  int i;
  t_init(&c, &cp);
  CHECK(c.friction_on == 0, "off after init");
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK && c.friction_on == 0, "off: every coefficient 0");
  CHECK(MA(ctrl_friction_begin)(&c, &t_friction, (real)0.1) == MA_CTRL_OK, "begin");
  feed(3000, (real)1.0, 0.0, 0);
  CHECK(MA(ctrl_friction_end)(&c, &e) == MA_CTRL_OK, "fit accepted (joint %d)", e.joint);
  CHECK(c.friction_on == 1, "on after the fit (the estimate is in the committed copy)");
  for (i = 0; i < MA_N; ++i) cp.fr_viscous[i] = cp.fr_coulomb_pos[i] = cp.fr_coulomb_neg[i] = 0;
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK && c.friction_on == 0, "off again at commit");
  cp.fr_coulomb_neg[MA_N - 1] = (real)-0.5;
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK && c.friction_on == 1, "one coefficient: on");
}

static void test_board_refuses(void) {
  static MA(board) b;
  MA(board_input) in;
  MA(msg_up) msg;
  ctrl_input full;
  int i;
  MA(board_init)(&b, 0, &t_scratch);
  MA(ctrl_params_get)(&b.c, &cp);
  cp.fr_viscous[0] = (real)0.5;
  CHECK(MA(ctrl_commit)(&b.c, &cp) == MA_CTRL_OK, "valid for ctrl_step");
  t_nominal_input(&b.c, &full);
  memset(&in, 0, sizeof in);
  for (i = 0; i < MA_DIM(N_ARM_MAX) && i < MA_N; ++i) {
    in.theta[i] = full.theta[i];
    in.dtheta[i] = full.dtheta[i];
  }
  for (i = 0; i < 6; ++i) in.f_h[i] = full.f_h[i];
  for (i = 0; i < MA_NU; ++i) in.z_d[i] = full.z_d[i];
  CHECK(MA(board_step_measure)(&b, &in, &msg) == MA_CTRL_FAULT, "board faults");
  CHECK(b.c.fault == MA_CTRL_FAULT_PARAMS, "with PARAMS: %d", b.c.fault);
}

int main(void) {
  t_init(&c, &cp);
  test_exact_and_prior_asymmetry();
  test_noise_bound();
  test_window_at_1_ms();
  test_prior_kept_within_the_noise();
  test_refusals();
  test_parameters_validated();
  test_compensation();
  test_compensation_flag();
  test_board_refuses();
  return t_report("test_friction");
}
