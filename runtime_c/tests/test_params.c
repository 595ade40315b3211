/* test_params.c: ctrl_init defaults, ctrl_validate's error code for each bad parameter (the
 * payload's mass, centre of mass and inertia included), ctrl_commit and ctrl_set_contact_frame
 * (what the step runs: only committed parameters; a refusal faults it), ctrl_reset, NULL
 * pointers. */
#include "test_util.h"

static controller c;
static ctrl_params cp;

static void fresh(void) {
  CHECK(t_init(&c, &cp) == MA_CTRL_OK, "init");
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK, "the defaults commit");
}

#define EXPECT_CODE(code, what)                                                       \
  do {                                                                                \
    int rc_ = MA(ctrl_validate)(&cp);                                                  \
    CHECK(rc_ == (code), "%s: validate returned %d, expected %d", what, rc_, code);   \
    fresh();                                                                          \
  } while (0)

static void test_defaults(void) {
  static const real lo[MA_N] = MA_DIM(JOINT_LOWER);
  static const real hi[MA_N] = MA_DIM(JOINT_UPPER);
  int i;
  fresh();
  CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_OK, "defaults validate");
  CHECK(cp.dt == (real)0.007, "default dt 7 ms");
  for (i = 0; i < 6; ++i) CHECK(cp.s_e[i] == (i == 2 ? 0 : 1), "S_e = diag(1,1,0,1,1,1)");
  for (i = 0; i < MA_NU - 6; ++i) CHECK(cp.s_i[i] == 0, "S_i = 0");
  for (i = 0; i < 9; ++i) CHECK(cp.R_e[i] == (i % 4 == 0 ? (real)1 : (real)0), "R_e = I");
  for (i = 0; i < MA_N; ++i) {
    CHECK(cp.q_min[i] == lo[i] && cp.q_max[i] == hi[i], "joint limits from the model, joint %d", i);
    CHECK(cp.tau_max[i] > (real)0, "tau_max positive");
  }
  for (i = 0; i < MA_NU; ++i) CHECK(c.integral[i] == (real)0, "integral cleared");
  CHECK(c.fault == MA_CTRL_FAULT_NONE && c.status == 0u && c.saturated_last == 0, "state clear");
}

static void test_gains(void) {
  const real bad[3] = {(real)-1, (real)NAN, (real)INFINITY};
  int k, j, b;
  for (b = 0; b < 3; ++b) {
    for (j = 0; j < MA_NU; j += MA_NU - 1) {
      for (k = 0; k < 5; ++k) {
        real *g[5];
        g[0] = cp.kp; g[1] = cp.kd; g[2] = cp.kf; g[3] = cp.ki; g[4] = cp.kv;
        g[k][j] = bad[b];
        EXPECT_CODE(MA_CTRL_ERR_GAIN, "bad gain");
      }
    }
    cp.hold_damping = bad[b];
    EXPECT_CODE(MA_CTRL_ERR_GAIN, "bad hold_damping");
  }
  /* zero gains are valid */
  for (j = 0; j < MA_NU; ++j) cp.kp[j] = cp.kd[j] = cp.kf[j] = cp.ki[j] = cp.kv[j] = (real)0;
  cp.hold_damping = (real)0;
  EXPECT_CODE(MA_CTRL_OK, "zero gains");
}

static void test_period(void) {
  const real bad[5] = {(real)0, (real)-0.007, (real)NAN, (real)INFINITY, (real)-INFINITY};
  int b;
  for (b = 0; b < 5; ++b) {
    cp.dt = bad[b];
    EXPECT_CODE(MA_CTRL_ERR_PERIOD, "bad dt");
  }
  cp.dt = (real)1e-4;
  EXPECT_CODE(MA_CTRL_OK, "small dt");
}

static void test_limits(void) {
  const real bad[4] = {(real)0, (real)-1, (real)NAN, (real)INFINITY};
  int b, j;
  for (b = 0; b < 4; ++b) {
    for (j = 0; j < MA_N; j += MA_N - 1) {
      cp.tau_max[j] = bad[b];
      EXPECT_CODE(MA_CTRL_ERR_LIMIT, "bad tau_max");
      cp.qd_max[j] = bad[b];
      EXPECT_CODE(MA_CTRL_ERR_LIMIT, "bad qd_max");
    }
    for (j = 0; j < MA_NU; j += MA_NU - 1) {
      cp.integral_max[j] = bad[b];
      EXPECT_CODE(MA_CTRL_ERR_LIMIT, "bad integral_max");
    }
    cp.f_max = bad[b];
    EXPECT_CODE(MA_CTRL_ERR_LIMIT, "bad f_max");
    cp.ref_max = bad[b];
    EXPECT_CODE(MA_CTRL_ERR_LIMIT, "bad ref_max");
  }
  /* plausibility: tau_max, ref_max and integral_max within MA_PARAM_MAX */
  for (j = 0; j < MA_N; j += MA_N - 1) {
    cp.tau_max[j] = (real)MA_PARAM_MAX;
    EXPECT_CODE(MA_CTRL_OK, "tau_max at MA_PARAM_MAX");
    cp.tau_max[j] = (real)1e30;
    EXPECT_CODE(MA_CTRL_ERR_LIMIT, "tau_max 1e30");
  }
  cp.ref_max = (real)1e30;
  EXPECT_CODE(MA_CTRL_ERR_LIMIT, "ref_max 1e30");
  cp.integral_max[0] = (real)1e30;
  EXPECT_CODE(MA_CTRL_ERR_LIMIT, "integral_max 1e30");
  for (j = 0; j < MA_N; j += MA_N - 1) {
    cp.q_min[j] = cp.q_max[j];
    EXPECT_CODE(MA_CTRL_ERR_LIMIT, "q_min == q_max");
    cp.q_min[j] = cp.q_max[j] + (real)1;
    EXPECT_CODE(MA_CTRL_ERR_LIMIT, "q_min > q_max");
    cp.q_min[j] = (real)NAN;
    EXPECT_CODE(MA_CTRL_ERR_LIMIT, "q_min NaN");
    cp.q_max[j] = (real)INFINITY;
    EXPECT_CODE(MA_CTRL_ERR_LIMIT, "q_max Inf");
  }
}

static void test_selection(void) {
  const int bad[3] = {2, -1, 7};
  int b, j;
  for (b = 0; b < 3; ++b) {
    for (j = 0; j < 6; ++j) {
      cp.s_e[j] = bad[b];
      EXPECT_CODE(MA_CTRL_ERR_SELECTION, "bad S_e flag");
    }
    for (j = 0; j < MA_NU - 6; ++j) {
      cp.s_i[j] = bad[b];
      EXPECT_CODE(MA_CTRL_ERR_SELECTION, "bad S_i flag");
    }
  }
  for (j = 0; j < 6; ++j) cp.s_e[j] = 1;
  for (j = 0; j < MA_NU - 6; ++j) cp.s_i[j] = 1;
  EXPECT_CODE(MA_CTRL_OK, "all position controlled");
}

static void test_frame(void) {
  int i;
  /* a valid rotation: 90 degrees about x */
  const real rx[9] = {1, 0, 0, 0, 0, 1, 0, -1, 0};
  for (i = 0; i < 9; ++i) cp.R_e[i] = rx[i];
  EXPECT_CODE(MA_CTRL_OK, "R_e rotation about x");
  for (i = 0; i < 9; ++i) cp.R_e[i] = (real)1.01 * cp.R_e[i];
  EXPECT_CODE(MA_CTRL_ERR_FRAME, "R_e scaled by 1.01");
  cp.R_e[8] = (real)-1; /* reflection: orthonormal, det -1 */
  EXPECT_CODE(MA_CTRL_ERR_FRAME, "R_e reflection");
  cp.R_e[3] = (real)0.1; /* skewed */
  EXPECT_CODE(MA_CTRL_ERR_FRAME, "R_e not orthogonal");
  for (i = 0; i < 9; ++i) cp.R_e[i] = (real)0;
  EXPECT_CODE(MA_CTRL_ERR_FRAME, "R_e zero");
  cp.R_e[4] = (real)NAN;
  EXPECT_CODE(MA_CTRL_ERR_FRAME, "R_e NaN");
  cp.R_e[0] = (real)INFINITY;
  EXPECT_CODE(MA_CTRL_ERR_FRAME, "R_e Inf");
}

static void test_singular_params(void) {
  cp.manipulability_min = (real)-0.01;
  EXPECT_CODE(MA_CTRL_ERR_SINGULAR, "negative manipulability threshold");
  cp.manipulability_min = (real)NAN;
  EXPECT_CODE(MA_CTRL_ERR_SINGULAR, "NaN manipulability threshold");
  cp.damping = (real)0;
  EXPECT_CODE(MA_CTRL_ERR_SINGULAR, "zero damping");
  cp.damping = (real)-0.05;
  EXPECT_CODE(MA_CTRL_ERR_SINGULAR, "negative damping");
  cp.damping = (real)INFINITY;
  EXPECT_CODE(MA_CTRL_ERR_SINGULAR, "Inf damping");
  cp.damping = (real)1e30;
  EXPECT_CODE(MA_CTRL_ERR_SINGULAR, "damping 1e30");
  cp.manipulability_min = (real)0;
  EXPECT_CODE(MA_CTRL_OK, "zero threshold (never damped)");
}

static void test_payload(void) {
  static const real def[MA_NPAYLOAD] = MA_DIM(PAYLOAD_DEFAULT);
  const real bad_mass[5] = {(real)0, (real)-1.5, (real)NAN, (real)INFINITY, (real)-INFINITY};
  int i, b;
  fresh();
  for (i = 0; i < MA_NPAYLOAD; ++i) CHECK(cp.payload[i] == def[i], "payload default %d", i);
  for (b = 0; b < 5; ++b) {
    cp.payload[0] = bad_mass[b];
    EXPECT_CODE(MA_CTRL_ERR_PAYLOAD, "bad mass");
  }
  for (i = 0; i < MA_NPAYLOAD; ++i) {
    cp.payload[i] = (real)NAN;
    EXPECT_CODE(MA_CTRL_ERR_PAYLOAD, "NaN payload entry");
  }
  /* centre of mass: within MA_PAYLOAD_COM_FACTOR radii of gyration of the described object
   * (at least MA_PAYLOAD_COM_MIN) of its described one, and |c| <= MA_PAYLOAD_COM_MAX */
  {
    double reach = MA_PAYLOAD_COM_FACTOR * sqrt((double)(def[4] + def[5] + def[6]) / (double)def[0]);
    if (reach < MA_PAYLOAD_COM_MIN) reach = MA_PAYLOAD_COM_MIN;
    for (i = 0; i < MA_NPAYLOAD; ++i) cp.payload[i] = def[i];
    cp.payload[1] = def[1] + (real)(0.6 * 0.99 * reach);
    cp.payload[3] = def[3] - (real)(0.8 * 0.99 * reach);
    EXPECT_CODE(MA_CTRL_OK, "com within the object's reach");
    cp.payload[1] = def[1] + (real)(0.6 * 1.01 * reach);
    cp.payload[3] = def[3] - (real)(0.8 * 1.01 * reach);
    EXPECT_CODE(MA_CTRL_ERR_PAYLOAD, "com beyond the object's reach");
    cp.payload[1] = (real)6; cp.payload[2] = (real)-6; cp.payload[3] = (real)6; /* |c| = 10.4 */
    EXPECT_CODE(MA_CTRL_ERR_PAYLOAD, "com beyond 10 m");
    cp.payload[1] = def[1]; cp.payload[2] = def[2]; cp.payload[3] = def[3];
  }
  /* inertia [xx, yy, zz, xy, xz, yz] */
  {
    const real ok1[6] = {1, 2, 2.5, 0.3, -0.2, 0.1};   /* SPD, triangle ok */
    const real ok2[6] = {1, 1, 2, 0, 0, 0};            /* triangle equality (flat disc) */
    const real notpd[6] = {1, 1, 1, 1, 0, 0};          /* xx yy - xy^2 = 0 */
    const real neg[6] = {-1, 2, 2, 0, 0, 0};
    const real indefinite[6] = {1, 1, 1, 0.9, 0.9, -0.9};
    const real tri[6] = {1, 1, 3, 0, 0, 0};            /* 1 + 1 < 3 */
    const real tri_rot[6] = {2, 2, 1, 1, 0, 0};        /* principal 1, 1, 3, rotated */
    const real *cases[7];
    const int want[7] = {MA_CTRL_OK, MA_CTRL_OK, MA_CTRL_ERR_PAYLOAD, MA_CTRL_ERR_PAYLOAD,
                         MA_CTRL_ERR_PAYLOAD, MA_CTRL_ERR_PAYLOAD, MA_CTRL_ERR_PAYLOAD};
    const char *what[7] = {"SPD inertia", "triangle equality", "singular inertia",
                           "negative moment", "indefinite inertia", "triangle inequality",
                           "triangle inequality, rotated"};
    /* scaled to the description's inertia (its trace / 6), within MA_PAYLOAD_MASS_FACTOR of
     * it: the shape checks are scale-free */
    const real scale = (def[4] + def[5] + def[6]) / (real)6;
    int k;
    cases[0] = ok1; cases[1] = ok2; cases[2] = notpd; cases[3] = neg; cases[4] = indefinite;
    cases[5] = tri; cases[6] = tri_rot;
    for (k = 0; k < 7; ++k) {
      for (i = 0; i < 6; ++i) cp.payload[4 + i] = scale * cases[k][i];
      CHECK(MA(ctrl_payload_valid)(cp.payload) == (want[k] == MA_CTRL_OK), "%s", what[k]);
      EXPECT_CODE(want[k], what[k]);
    }
  }
  /* plausibility: mass and inertia trace within MA_PAYLOAD_MASS_FACTOR of the description's */
  for (i = 0; i < MA_NPAYLOAD; ++i) cp.payload[i] = def[i];
  cp.payload[0] = (real)(0.99 * MA_PAYLOAD_MASS_FACTOR) * def[0];
  EXPECT_CODE(MA_CTRL_OK, "mass just within the factor");
  cp.payload[0] = (real)(1.01 * MA_PAYLOAD_MASS_FACTOR) * def[0];
  EXPECT_CODE(MA_CTRL_ERR_PAYLOAD, "mass beyond the factor");
  cp.payload[0] = (real)1e30;
  EXPECT_CODE(MA_CTRL_ERR_PAYLOAD, "mass 1e30");
  cp.payload[0] = def[0];
  for (i = 4; i < 7; ++i) cp.payload[i] = (real)(1.01 * MA_PAYLOAD_MASS_FACTOR) * def[i];
  EXPECT_CODE(MA_CTRL_ERR_PAYLOAD, "inertia beyond the factor");
  for (i = 0; i < MA_NPAYLOAD; ++i) cp.payload[i] = def[i];
  EXPECT_CODE(MA_CTRL_OK, "the description's payload");
  CHECK(MA(ctrl_payload_valid)(NULL) == 0, "payload_valid NULL");
  /* reset keeps the payload */
  cp.payload[0] = (real)2;
  MA(ctrl_reset)(&c);
  CHECK(cp.payload[0] == (real)2, "reset keeps the payload");
  fresh();
}

static void test_reset_and_null(void) {
  ctrl_input in;
  ctrl_output out;
  int i;
  fresh();
  for (i = 0; i < MA_NU; ++i) c.integral[i] = (real)3;
  c.fault = MA_CTRL_FAULT_SENSOR;
  c.status = 0xffu;
  c.saturated_last = 1;
  MA(ctrl_reset)(&c);
  for (i = 0; i < MA_NU; ++i) CHECK(c.integral[i] == (real)0, "reset clears the integral");
  CHECK(c.fault == MA_CTRL_FAULT_NONE && c.status == 0u && c.saturated_last == 0,
        "reset clears fault, flags, saturation memory");
  CHECK(cp.kp[0] == (real)400 && cp.dt == (real)0.007, "reset keeps the parameters");
  CHECK(MA(ctrl_init)(NULL, &t_scratch) == MA_CTRL_ERR_NULL, "init NULL");
  CHECK(MA(ctrl_init)(&c, NULL) == MA_CTRL_ERR_NULL, "init without a scratch");
  CHECK(MA(ctrl_validate)(NULL) == MA_CTRL_ERR_NULL, "validate NULL");
  MA(ctrl_reset)(NULL);
  t_nominal_input(&c, &in);
  CHECK(MA(ctrl_step)(NULL, &in, &out) == MA_CTRL_ERR_NULL, "step NULL controller");
  CHECK(MA(ctrl_step)(&c, NULL, &out) == MA_CTRL_ERR_NULL, "step NULL input");
  CHECK(MA(ctrl_step)(&c, &in, NULL) == MA_CTRL_ERR_NULL, "step NULL output");
  CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_OK, "step nominal");
}

/* What the step runs is what was committed: init commits nothing, a field written without a
 * commit is not seen, a refused commit (or contact frame) faults the step until a commit
 * succeeds and a reset clears the latched fault; the identifications' results are committed. */
static void test_commit(void) {
  ctrl_input in;
  ctrl_output out;
  const real rz[9] = {0, 1, 0, -1, 0, 0, 0, 0, 1}; /* 90 degrees about z */
  real tare_raw[MA_NU];
  int i, rc, saturated = 0;
  CHECK(t_init(&c, &cp) == MA_CTRL_OK, "init");
  CHECK(c.committed == 0u, "init commits nothing");
  t_nominal_input(&c, &in);
  rc = MA(ctrl_step)(&c, &in, &out);
  CHECK(rc == MA_CTRL_FAULT && out.fault == MA_CTRL_FAULT_PARAMS && (out.status & MA_CTRL_HOLD),
        "a step before any commit holds with PARAMS: rc %d fault %d", rc, out.fault);
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK && c.committed == MA_CTRL_COMMITTED, "commit");
  MA(ctrl_reset)(&c);
  CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_OK, "committed defaults step");
  /* written, not committed: the step does not see it (a NaN gain, a torque limit of 1 mN m) */
  cp.kp[0] = (real)NAN;
  for (i = 0; i < MA_N; ++i) cp.tau_max[i] = (real)1e-3;
  rc = MA(ctrl_step)(&c, &in, &out);
  for (i = 0; i < MA_N; ++i) saturated |= fabs((double)out.tau[i]) > (double)cp.tau_max[i];
  CHECK(rc == MA_CTRL_OK && !(out.status & MA_CTRL_SATURATED) && saturated,
        "uncommitted fields unseen: rc %d status %u", rc, out.status);
  /* the bad gain committed: refused, and the step faults as it did when it validated */
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_ERR_GAIN && c.committed == 0u, "NaN gain refused");
  rc = MA(ctrl_step)(&c, &in, &out);
  CHECK(rc == MA_CTRL_FAULT && out.fault == MA_CTRL_FAULT_PARAMS, "refused commit: PARAMS");
  cp.kp[0] = (real)400;
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK, "fixed gain commits");
  CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_FAULT && out.fault == MA_CTRL_FAULT_PARAMS,
        "the fault latches until reset");
  MA(ctrl_reset)(&c);
  rc = MA(ctrl_step)(&c, &in, &out);
  CHECK(rc == MA_CTRL_OK && (out.status & MA_CTRL_SATURATED), "committed 1 mN m limit saturates");
  for (i = 0; i < MA_N; ++i)
    CHECK(fabs((double)out.tau[i]) <= (double)c.active.tau_max[i] &&
              c.active.tau_max[i] == (real)1e-3,
          "|tau_%d| = %g within the committed limit", i, (double)out.tau[i]);
  /* the contact frame alone: checked and committed, the caller's pending changes stay its own */
  fresh();
  cp.kd[0] = (real)-1;
  CHECK(MA(ctrl_set_contact_frame)(&c, rz) == MA_CTRL_OK, "a rotation is set");
  for (i = 0; i < 9; ++i) CHECK(c.active.R_e[i] == rz[i], "R_e[%d] committed", i);
  CHECK(c.active.kd[0] == (real)40 && MA(ctrl_step)(&c, &in, &out) == MA_CTRL_OK,
        "a pending bad gain stays uncommitted");
  {
    ctrl_params got;
    MA(ctrl_params_get)(&c, &got);
    CHECK(got.R_e[4] == rz[4] && got.kd[0] == (real)40, "ctrl_params_get: the committed copy");
  }
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_ERR_GAIN, "and is refused when committed");
  fresh();
  {
    real skew[9];
    for (i = 0; i < 9; ++i) skew[i] = rz[i];
    skew[0] = (real)0.1;
    CHECK(MA(ctrl_set_contact_frame)(&c, skew) == MA_CTRL_ERR_FRAME && c.committed == 0u,
          "a non-rotation is refused");
    CHECK(c.active.R_e[0] != (real)0.1, "and not written");
    rc = MA(ctrl_step)(&c, &in, &out);
    CHECK(rc == MA_CTRL_FAULT && out.fault == MA_CTRL_FAULT_PARAMS, "refused frame: PARAMS");
  }
  /* a tare's bias goes into the committed copy, not into the caller's parameters */
  fresh();
  CHECK(MA(ctrl_tare_begin)(&c, &t_tare) == MA_CTRL_OK, "tare begins");
  for (i = 0; i < MA_NU; ++i) tare_raw[i] = (real)(0.25 * (i + 1));
  CHECK(MA(ctrl_tare_add)(&c, tare_raw, NULL) == MA_CTRL_OK, "tare sample");
  CHECK(MA(ctrl_tare_end)(&c) == MA_CTRL_OK, "tare ends");
  for (i = 0; i < MA_NU; ++i)
    CHECK(cp.f_h_bias[i] == (real)0 && c.active.f_h_bias[i] == tare_raw[i],
          "tared bias %d committed", i);
  CHECK(c.committed == MA_CTRL_COMMITTED, "the tare keeps the controller committed");
  CHECK(MA(ctrl_commit)(NULL, &cp) == MA_CTRL_ERR_NULL, "commit NULL");
  CHECK(MA(ctrl_commit)(&c, NULL) == MA_CTRL_ERR_NULL, "commit NULL parameters");
  CHECK(MA(ctrl_set_contact_frame)(NULL, rz) == MA_CTRL_ERR_NULL &&
            MA(ctrl_set_contact_frame)(&c, NULL) == MA_CTRL_ERR_NULL,
        "set_contact_frame NULL");
  fresh();
}

int main(void) {
  test_commit();
  test_defaults();
  fresh();
  test_gains();
  test_period();
  test_limits();
  test_selection();
  test_frame();
  test_singular_params();
  test_payload();
  test_reset_and_null();
  return t_report("test_params");
}
