/* test_safety.c: every safety behaviour of ctrl_step.
 *  - NaN, +-Inf, huge / out-of-range values in theta, dtheta, f_h and each reference ->
 *    the fault code, the documented safe output (gravity hold when theta and dtheta are usable,
 *    zero torque otherwise), never a NaN torque;
 *  - faults latch until ctrl_reset; a numeric fault (overflow inside the law) too;
 *  - denormal inputs are not faults;
 *  - torque saturation: flag, clipping to exactly +-tau_max;
 *  - the force integral: clamped with a flag, frozen while saturated (anti-windup), not
 *    updated on a faulted step;
 *  - the damped inverse: flag iff an arm's manipulability < threshold, and then the torques
 *    are the generated control_dls kernel's (the exact ones otherwise), also at an exactly
 *    singular wrist. */
#include "test_util.h"

static controller c;
static ctrl_params cp;
static ctrl_input in;
static ctrl_output out;
static MA(step_work) w2;
static real terms2[MA_DIM(NTERMS)];

/* The gravity hold the header documents: L(theta, 0, 0) - hold_damping dtheta, saturated. */
static void expected_hold(const controller *cc, const ctrl_input *x, real *tau) {
  static const real zero[MA_NU > MA_N ? MA_NU : MA_N];
  real tf[MA_N], tm[MA_N];
  int i;
  MA(measure)(x->theta, zero, zero, zero, cc->active.payload, NULL, NULL, NULL, NULL, NULL, terms2,
              &w2);
  MA(control_dls)(terms2, zero, zero, zero, &cc->active.damping, cc->active.payload, tm, tf, &w2);
  for (i = 0; i < MA_N; ++i) tau[i] = t_clamp(tm[i] - cc->active.hold_damping * x->dtheta[i],
                                               cc->active.tau_max[i]);
}

static void fresh(void) {
  t_init(&c, &cp);
  MA(ctrl_commit)(&c, &cp);
  t_nominal_input(&c, &in);
}

static void check_hold(const char *what) {
  real tau[MA_N];
  expected_hold(&c, &in, tau);
  CHECK(t_all_finite(out.tau, MA_N), "%s: finite torque", what);
  CHECK((out.status & MA_CTRL_HOLD) && !(out.status & MA_CTRL_ZERO), "%s: HOLD flag (status %u)",
        what, out.status);
  CHECK(t_rel_err(out.tau, tau, MA_N, 1.0) < T_TOL, "%s: tau is the gravity hold (err %g)", what,
        t_rel_err(out.tau, tau, MA_N, 1.0));
  CHECK(t_all_zero(out.tau_f, MA_N), "%s: no tau_f", what);
}

static void check_zero(const char *what) {
  CHECK(t_all_zero(out.tau, MA_N), "%s: zero torque", what);
  CHECK((out.status & MA_CTRL_ZERO) && !(out.status & MA_CTRL_HOLD), "%s: ZERO flag (status %u)",
        what, out.status);
}

static void test_nominal(void) {
  int rc;
  fresh();
  rc = MA(ctrl_step)(&c, &in, &out);
  CHECK(rc == MA_CTRL_OK, "nominal step rc %d (fault %d)", rc, out.fault);
  CHECK(out.fault == MA_CTRL_FAULT_NONE, "no fault");
  CHECK(!(out.status & (MA_CTRL_HOLD | MA_CTRL_ZERO | MA_CTRL_DAMPED)), "status %u", out.status);
  CHECK(t_all_finite(out.tau, MA_N), "finite");
}

/* Each input field, each bad value, a few indices. */
enum { F_THETA, F_DTHETA, F_FH, F_ZD, F_UD, F_DUD, F_HD, F_COUNT };
static const char *field_name[F_COUNT] = {"theta", "dtheta", "f_h", "z_d", "u_d", "du_d", "h_d"};

static real *field(ctrl_input *x, int f) {
  switch (f) {
    case F_THETA: return x->theta;
    case F_DTHETA: return x->dtheta;
    case F_FH: return x->f_h;
    case F_ZD: return x->z_d;
    case F_UD: return x->u_d;
    case F_DUD: return x->du_d;
    default: return x->h_d;
  }
}

static void test_bad_inputs(void) {
  int f, b, k, cases = 0;
  char what[160];
  for (f = 0; f < F_COUNT; ++f) {
    int len = (f <= F_DTHETA) ? MA_N : MA_NU;
    int idx[3];
    idx[0] = 0; idx[1] = len / 2; idx[2] = len - 1;
    for (b = 0; b < 6; ++b) {
      for (k = 0; k < 3; ++k) {
        real v;
        int rc, expect;
        fresh();
        switch (b) {
          case 0: v = (real)NAN; break;
          case 1: v = (real)INFINITY; break;
          case 2: v = (real)-INFINITY; break;
          case 3: v = (real)(T_REAL_MAX / 4); break;      /* huge, finite */
          case 4: v = -(real)1e30; break;                 /* huge, finite */
          default: /* just out of range */
            if (f == F_THETA) v = cp.q_max[idx[k]] + (real)0.01;
            else if (f == F_DTHETA) v = -(real)1.01 * cp.qd_max[idx[k]];
            else if (f == F_FH) v = (real)1.01 * cp.f_max;
            else v = -(real)1.01 * cp.ref_max;
        }
        field(&in, f)[idx[k]] = v;
        rc = MA(ctrl_step)(&c, &in, &out);
        expect = f <= F_DTHETA ? MA_CTRL_FAULT_STATE
                 : (f == F_FH ? MA_CTRL_FAULT_SENSOR : MA_CTRL_FAULT_REFERENCE);
        sprintf(what, "%s[%d] = %g", field_name[f], idx[k], (double)v);
        CHECK(rc == MA_CTRL_FAULT, "%s: rc %d", what, rc);
        CHECK(out.fault == expect && c.fault == expect, "%s: fault %d, expected %d", what,
              out.fault, expect);
        CHECK(t_all_finite(out.tau, MA_N), "%s: NaN torque", what);
        if (f <= F_DTHETA) check_zero(what);
        else check_hold(what);
        ++cases;
      }
    }
  }
  printf("bad inputs: %d cases\n", cases);
}

static void test_denormal_inputs(void) {
  int f, i, rc;
  fresh();
  for (f = 0; f < F_COUNT; ++f) {
    int len = (f <= F_DTHETA) ? MA_N : MA_NU;
    real *x = field(&in, f);
    if (f == F_THETA || f == F_ZD) continue; /* positions stay where they are */
    for (i = 0; i < len; ++i) x[i] = (real)(T_REAL_MIN / 8) * (real)(i % 2 ? 1 : -1);
  }
  rc = MA(ctrl_step)(&c, &in, &out);
  CHECK(rc == MA_CTRL_OK, "denormal inputs are not faults: rc %d fault %d", rc, out.fault);
  CHECK(t_all_finite(out.tau, MA_N), "denormal inputs: finite torque");
}

static void test_latch(void) {
  int rc, i;
  fresh();
  in.f_h[3] = (real)NAN;
  rc = MA(ctrl_step)(&c, &in, &out);
  CHECK(rc == MA_CTRL_FAULT && out.fault == MA_CTRL_FAULT_SENSOR, "sensor fault");
  in.f_h[3] = (real)0;
  for (i = 0; i < 5; ++i) {
    rc = MA(ctrl_step)(&c, &in, &out);
    CHECK(rc == MA_CTRL_FAULT && out.fault == MA_CTRL_FAULT_SENSOR, "latched, step %d", i);
    check_hold("latched with good input");
  }
  /* a second, different fault while latched: the first cause stays; the state is unusable
   * now, so zero torque */
  in.theta[0] = (real)INFINITY;
  rc = MA(ctrl_step)(&c, &in, &out);
  CHECK(rc == MA_CTRL_FAULT && out.fault == MA_CTRL_FAULT_SENSOR, "first cause kept");
  check_zero("latched, then bad theta");
  in.theta[0] = cp.q_min[0] + (real)0.4 * (cp.q_max[0] - cp.q_min[0]);
  if (cp.q_max[0] - cp.q_min[0] >= (real)100) in.theta[0] = (real)0.3;
  rc = MA(ctrl_step)(&c, &in, &out);
  CHECK(rc == MA_CTRL_FAULT, "still latched");
  check_hold("latched, theta good again");
  MA(ctrl_reset)(&c);
  rc = MA(ctrl_step)(&c, &in, &out);
  CHECK(rc == MA_CTRL_OK && out.fault == MA_CTRL_FAULT_NONE, "reset clears the fault");
  CHECK(!(out.status & (MA_CTRL_HOLD | MA_CTRL_ZERO)), "normal output after reset");
}

static void test_numeric_fault(void) {
  real before[MA_NU];
  int i, rc;
  fresh();
  for (i = 0; i < MA_NU; ++i) cp.kp[i] = (real)(T_REAL_MAX / 2);
  CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_ERR_GAIN, "huge gains are refused (MA_LOOP_GAIN_MAX)");
  fresh();
  /* valid parameters that still overflow: the largest force gain on wrenches near the
   * largest finite number (f_max raised to let them through) */
  cp.f_max = (real)T_REAL_MAX;
  for (i = 0; i < MA_NU; ++i) {
    cp.kf[i] = (real)MA_PARAM_MAX;
    c.integral[i] = (real)0.25;
    before[i] = c.integral[i];
    in.f_h[i] = (real)(T_REAL_MAX / 4);
  }
  for (i = 0; i < 6; ++i) cp.s_e[i] = 0; /* every object direction force-controlled */
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK, "the largest finite parameters are valid");
  rc = MA(ctrl_step)(&c, &in, &out);
  CHECK(rc == MA_CTRL_FAULT && out.fault == MA_CTRL_FAULT_NUMERIC, "overflow -> numeric fault "
        "(rc %d fault %d)", rc, out.fault);
  check_hold("numeric fault");
  for (i = 0; i < MA_NU; ++i) CHECK(c.integral[i] == before[i], "integral untouched on a fault");
  for (i = 0; i < MA_NU; ++i) cp.kf[i] = (real)0;
  MA(ctrl_commit)(&c, &cp);
  rc = MA(ctrl_step)(&c, &in, &out);
  CHECK(rc == MA_CTRL_FAULT && out.fault == MA_CTRL_FAULT_NUMERIC, "numeric fault latched");
  MA(ctrl_reset)(&c);
  CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_OK, "reset");
}

static void test_saturation(void) {
  int i, rc, clipped = 0;
  fresh();
  for (i = 0; i < MA_N; ++i) cp.tau_max[i] = (real)1;
  MA(ctrl_commit)(&c, &cp);
  rc = MA(ctrl_step)(&c, &in, &out);
  CHECK(rc == MA_CTRL_OK, "saturating step rc %d", rc);
  CHECK(out.status & MA_CTRL_SATURATED, "SATURATED flag");
  CHECK(c.saturated_last == 1, "saturation remembered for anti-windup");
  for (i = 0; i < MA_N; ++i) {
    real raw = out.tau_pm[i] + out.tau_f[i];
    CHECK(out.tau[i] == t_clamp(raw, cp.tau_max[i]), "tau[%d] = clamp(sum)", i);
    CHECK(fabs((double)out.tau[i]) <= (double)cp.tau_max[i], "|tau[%d]| <= tau_max", i);
    clipped += fabs((double)raw) > (double)cp.tau_max[i];
  }
  CHECK(clipped > 0, "some joint clipped");
  fresh();
  for (i = 0; i < MA_N; ++i) cp.tau_max[i] = (real)1e6;
  MA(ctrl_commit)(&c, &cp);
  rc = MA(ctrl_step)(&c, &in, &out);
  CHECK(rc == MA_CTRL_OK && !(out.status & MA_CTRL_SATURATED), "no flag when within limits");
  for (i = 0; i < MA_N; ++i)
    CHECK(out.tau[i] == out.tau_pm[i] + out.tau_f[i], "tau = sum of the terms");
}

static void test_integral(void) {
  real prev[MA_NU];
  int i, rc;
  /* clamping */
  fresh();
  for (i = 0; i < MA_NU; ++i) {
    cp.integral_max[i] = (real)1e-3;
    in.h_d[i] = (real)(i % 2 ? 500 : -500);
  }
  for (i = 0; i < MA_N; ++i) cp.tau_max[i] = (real)1e6;
  MA(ctrl_commit)(&c, &cp);
  rc = MA(ctrl_step)(&c, &in, &out);
  CHECK(rc == MA_CTRL_OK && (out.status & MA_CTRL_INTEGRAL_CLAMPED), "INTEGRAL_CLAMPED flag");
  for (i = 0; i < MA_NU; ++i)
    CHECK(c.integral[i] == (i % 2 ? cp.integral_max[i] : -cp.integral_max[i]),
          "integral[%d] = %g clamped to +-%g", i, (double)c.integral[i],
          (double)cp.integral_max[i]);
  /* one unsaturated step integrates e_h dt exactly */
  fresh();
  for (i = 0; i < MA_N; ++i) cp.tau_max[i] = (real)1e6;
  for (i = 0; i < MA_NU; ++i) c.integral[i] = prev[i] = (real)0.5;
  MA(ctrl_commit)(&c, &cp);
  rc = MA(ctrl_step)(&c, &in, &out);
  CHECK(rc == MA_CTRL_OK && !(out.status & MA_CTRL_INTEGRAL_FROZEN), "integrating");
  for (i = 0; i < MA_NU; ++i)
    CHECK(fabs((double)(c.integral[i] - (prev[i] + (in.h_d[i] - out.h_c[i]) * cp.dt))) < 1e-5,
          "integral[%d] += e_h dt", i);
  /* anti-windup: a saturated step, then the integral is frozen for the next step */
  for (i = 0; i < MA_N; ++i) cp.tau_max[i] = (real)1e-3;
  MA(ctrl_commit)(&c, &cp);
  rc = MA(ctrl_step)(&c, &in, &out);
  CHECK(rc == MA_CTRL_OK && (out.status & MA_CTRL_SATURATED), "saturated");
  CHECK(!(out.status & MA_CTRL_INTEGRAL_FROZEN), "not frozen yet (last step unsaturated)");
  for (i = 0; i < MA_NU; ++i) prev[i] = c.integral[i];
  rc = MA(ctrl_step)(&c, &in, &out);
  CHECK(rc == MA_CTRL_OK && (out.status & MA_CTRL_INTEGRAL_FROZEN), "FROZEN after saturation");
  for (i = 0; i < MA_NU; ++i) CHECK(c.integral[i] == prev[i], "integral[%d] frozen", i);
  for (i = 0; i < MA_N; ++i) cp.tau_max[i] = (real)1e6; /* saturation ends */
  MA(ctrl_commit)(&c, &cp);
  rc = MA(ctrl_step)(&c, &in, &out);
  CHECK(rc == MA_CTRL_OK && (out.status & MA_CTRL_INTEGRAL_FROZEN) &&
        !(out.status & MA_CTRL_SATURATED), "still frozen for the step after the last saturated");
  for (i = 0; i < MA_NU; ++i) CHECK(c.integral[i] == prev[i], "integral[%d] still frozen", i);
  rc = MA(ctrl_step)(&c, &in, &out);
  CHECK(rc == MA_CTRL_OK && !(out.status & MA_CTRL_INTEGRAL_FROZEN), "integrating again");
  for (i = 0; i < MA_NU; ++i)
    CHECK(fabs((double)(c.integral[i] - (prev[i] + (in.h_d[i] - out.h_c[i]) * cp.dt))) < 1e-5,
          "integral[%d] resumes", i);
}

/* With all gains zero, S = I (everything position controlled) and du_d = a, x_p = a and
 * x_f = 0; with S = 0 (everything force controlled) and h_d = b, x_p = 0 and x_f = b. So the
 * torques must be the generated kernels' for those x. */
static void setup_direct(int position) {
  int i;
  fresh();
  for (i = 0; i < MA_NU; ++i) cp.kp[i] = cp.kd[i] = cp.kf[i] = cp.ki[i] = cp.kv[i] = (real)0;
  for (i = 0; i < 6; ++i) cp.s_e[i] = position;
  for (i = 0; i < MA_NU - 6; ++i) cp.s_i[i] = position;
  for (i = 0; i < MA_N; ++i) cp.tau_max[i] = (real)1e6;
  for (i = 0; i < MA_NU; ++i) {
    in.du_d[i] = (real)0.3 * (real)((i % 5) - 2);
    in.h_d[i] = (real)2 * (real)((i % 3) - 1);
  }
}

static void check_direct(int damped, const char *what) {
  static const real zero[MA_NU > MA_N ? MA_NU : MA_N];
  real tpm[MA_N], tf[MA_N], tpm2[MA_N], tf2[MA_N];
  int rc;
  MA(ctrl_commit)(&c, &cp);
  rc = MA(ctrl_step)(&c, &in, &out);
  CHECK(rc == MA_CTRL_OK, "%s: rc %d fault %d", what, rc, out.fault);
  CHECK(!!(out.status & MA_CTRL_DAMPED) == damped, "%s: DAMPED flag %d (status %u)", what,
        damped, out.status);
  MA(measure)(in.theta, in.dtheta, NULL, NULL, cp.payload, NULL, NULL, NULL, NULL, NULL, terms2,
              &w2);
  if (damped) {
    MA(control_dls)(terms2, zero, in.du_d, zero, &cp.damping, cp.payload, tpm, tf, &w2);
    MA(control_dls)(terms2, zero, zero, in.h_d, &cp.damping, cp.payload, tpm2, tf2, &w2);
  } else {
    MA(control)(terms2, zero, in.du_d, zero, cp.payload, tpm, tf, &w2);
    MA(control)(terms2, zero, zero, in.h_d, cp.payload, tpm2, tf2, &w2);
  }
  if (cp.s_e[0]) {
    CHECK(t_rel_err(out.tau_pm, tpm, MA_N, 1e-9) < T_TOL, "%s: tau_pm (err %g)", what,
          t_rel_err(out.tau_pm, tpm, MA_N, 1e-9));
    /* Psi_bar = I - R_a S_i R_a^T: zero up to round-off */
    CHECK(t_rel_err(out.tau_f, zero, MA_N, 1.0) < T_TOL, "%s: tau_f = 0", what);
  } else {
    /* x_p = 0: tau_pm is L alone */
    CHECK(t_rel_err(out.tau_pm, tpm2, MA_N, 1e-9) < T_TOL, "%s: tau_pm = L (err %g)", what,
          t_rel_err(out.tau_pm, tpm2, MA_N, 1e-9));
    CHECK(t_rel_err(out.tau_f, tf2, MA_N, 1e-9) < T_TOL, "%s: tau_f (err %g)", what,
          t_rel_err(out.tau_f, tf2, MA_N, 1e-9));
  }
}

static void test_damped(void) {
  int position, i, below;
  char what[96];
  for (position = 0; position <= 1; ++position) {
    setup_direct(position);
    cp.manipulability_min = (real)0;
    sprintf(what, "threshold 0, S = %d", position);
    check_direct(0, what);
    setup_direct(position);
    cp.manipulability_min = (real)1e6; /* far above any arm's manipulability: forced */
    sprintf(what, "threshold 1e6, S = %d", position);
    check_direct(1, what);
  }
  /* the flag follows the reported manipulability against the default threshold */
  setup_direct(1);
  MA(ctrl_commit)(&c, &cp);
  MA(ctrl_step)(&c, &in, &out);
  for (below = 0, i = 0; i < MA_R; ++i) below |= out.manipulability[i] < cp.manipulability_min;
  CHECK(!!(out.status & MA_CTRL_DAMPED) == below, "flag iff w < threshold");
  /* an exactly singular wrist (joint 5 of arm 0 at 0, PUMA-like arms): damped, finite */
  if (MA_N >= 6 && cp.q_min[4] < (real)0 && cp.q_max[4] > (real)0) {
    setup_direct(1);
    in.theta[4] = (real)0;
    sprintf(what, "singular wrist");
    check_direct(1, what);
    CHECK(out.manipulability[0] < cp.manipulability_min, "singular wrist: w = %g",
          (double)out.manipulability[0]);
    /* the safe output at a singular wrist is still the gravity hold */
    in.f_h[0] = (real)NAN;
    MA(ctrl_step)(&c, &in, &out);
    check_hold("fault at a singular wrist");
  }
}

/* A tau_max raised past the model's limit never raises the hold: with a hold that would ask
 * for far more (fast joints, the largest hold damping), every joint holds at
 * MA_HOLD_TORQUE_FRACTION of the model's own limit. */
static void test_hold_within_model_limit(void) {
  static const real limit[MA_N] = MA_DIM(TAU_MAX);
  int i, rc;
  fresh();
  for (i = 0; i < MA_N; ++i) cp.tau_max[i] = (real)MA_PARAM_MAX;
  cp.hold_damping = (real)MA_PARAM_MAX;
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK, "tau_max at MA_PARAM_MAX is valid");
  for (i = 0; i < MA_N; ++i) in.dtheta[i] = (real)(i % 2 ? 0.5 : -0.5);
  in.f_h[0] = (real)NAN; /* a sensor fault: the hold */
  rc = MA(ctrl_step)(&c, &in, &out);
  CHECK(rc == MA_CTRL_FAULT && (out.status & MA_CTRL_HOLD), "sensor fault holds (rc %d)", rc);
  for (i = 0; i < MA_N; ++i) {
    const double lim = (double)limit[i];
    const double bound = (double)MA_HOLD_TORQUE_FRACTION * (lim < 1e8 ? lim : 500.0);
    CHECK(fabs(fabs((double)out.tau[i]) - bound) <= 1e-6 * bound,
          "joint %d holds at the model's fraction: |tau| %g, bound %g", i, (double)out.tau[i],
          bound);
  }
}

int main(void) {
  test_hold_within_model_limit();
  test_nominal();
  test_bad_inputs();
  test_denormal_inputs();
  test_latch();
  test_numeric_fault();
  test_saturation();
  test_integral();
  test_damped();
  return t_report("test_safety");
}
