/* test_payload.c: payload identification (ctrl_payload_begin / _add / _end) on synthetic wrist
 * wrenches of a known payload at rest: exact recovery of m and c, the inertia scaled by the
 * mass ratio, the bias subtracted, rank and condition reported, and every error path.
 *
 * Synthetic data: at rest the hands' resultant at O_a is f_a = [-m g; -(R_a c) x m g]. The
 * generated sensor map is linear in the wrist wrenches, f_a = G_1 f_h1 + G_rest f_rest; the
 * test draws the other hands' wrenches at random (they squeeze the object) and solves the 6 x 6
 * system G_1 f_h1 = f_a - G_rest f_rest for hand 1, so the sensor map gives back f_a exactly. */
#include "test_util.h"

static controller c;
static ctrl_params cp;
static MA(step_work) w2;

static const real g_world[3] = MA_DIM(GRAVITY);

/* y = R x, R column-major */
static void rotv(const real *R, const real *x, real *y) {
  int i;
  for (i = 0; i < 3; ++i) y[i] = R[i] * x[0] + R[i + 3] * x[1] + R[i + 6] * x[2];
}

static void cross(const real *a, const real *b, real *y) {
  y[0] = a[1] * b[2] - a[2] * b[1];
  y[1] = a[2] * b[0] - a[0] * b[2];
  y[2] = a[0] * b[1] - a[1] * b[0];
}

/* f_a of the sensor map for wrist wrenches f (theta at rest) */
static void resultant(const real *theta, const real *f, real *f_a) {
  static const real zeros[MA_N > 6 ? MA_N : 6] = {0};
  MA(sensor)(theta, zeros, f, zeros, cp.payload, NULL, f_a, &w2);
}

/* Solve the 6 x 6 a x = b (column-major a, overwritten) by Gaussian elimination with partial
 * pivoting (test code, double). */
static int solve6(double *a, double *b) {
  int i, j, k;
  for (k = 0; k < 6; ++k) {
    int piv = k;
    for (i = k + 1; i < 6; ++i)
      if (fabs(a[i + 6 * k]) > fabs(a[piv + 6 * k])) piv = i;
    if (fabs(a[piv + 6 * k]) < 1e-12) return 0;
    if (piv != k) {
      for (j = 0; j < 6; ++j) { double t = a[k + 6 * j]; a[k + 6 * j] = a[piv + 6 * j]; a[piv + 6 * j] = t; }
      { double t = b[k]; b[k] = b[piv]; b[piv] = t; }
    }
    for (i = k + 1; i < 6; ++i) {
      double f = a[i + 6 * k] / a[k + 6 * k];
      for (j = k; j < 6; ++j) a[i + 6 * j] -= f * a[k + 6 * j];
      b[i] -= f * b[k];
    }
  }
  for (i = 5; i >= 0; --i) {
    double acc = b[i];
    for (j = i + 1; j < 6; ++j) acc -= a[i + 6 * j] * b[j];
    b[i] = acc / a[i + 6 * i];
  }
  return 1;
}

/* Wrist wrenches (hand axes, unbiased) of an object (mass m, com com in the object frame) held
 * at rest at theta, with squeezing wrenches of size `squeeze` on the other hands. */
static void synthetic_wrenches(const real *theta, real m, const real *com, real squeeze,
                               int seed, real *f_h) {
  real R_a[9], rho[3], mg[3], f_a[6], f_rest[6], unit_f[6];
  double G1[36], rhs[6];
  int i, j;
  MA(z)(theta, NULL, R_a, NULL, &w2);
  rotv(R_a, com, rho);
  for (i = 0; i < 3; ++i) mg[i] = m * g_world[i];
  for (i = 0; i < 3; ++i) f_a[i] = -mg[i];
  cross(rho, mg, f_a + 3);
  for (i = 3; i < 6; ++i) f_a[i] = -f_a[i];
  /* the other hands: a deterministic "random" squeeze */
  for (i = 0; i < MA_NU; ++i) f_h[i] = (i < 6) ? (real)0 : squeeze * (real)(((i * 7 + seed * 13) % 11) - 5) / (real)5;
  resultant(theta, f_h, f_rest);
  /* G_1: the sensor map's columns for hand 1 */
  for (j = 0; j < 6; ++j) {
    real e[MA_NU];
    for (i = 0; i < MA_NU; ++i) e[i] = (real)0;
    e[j] = (real)1;
    resultant(theta, e, unit_f);
    for (i = 0; i < 6; ++i) G1[i + 6 * j] = (double)unit_f[i];
  }
  for (i = 0; i < 6; ++i) rhs[i] = (double)(f_a[i] - f_rest[i]);
  CHECK(solve6(G1, rhs), "G_1 invertible");
  for (i = 0; i < 6; ++i) f_h[i] = (real)rhs[i];
}

/* Three poses: the nominal state and two with the wrists turned (the object's orientation, and
 * so gravity in the object frame, changes; the state need not close the chain: the sensor map
 * and z are evaluated as the identification evaluates them). */
static void poses(real theta[3][MA_N]) {
  ctrl_input in;
  int k, i;
  t_nominal_input(&c, &in);
  for (k = 0; k < 3; ++k)
    for (i = 0; i < MA_N; ++i) theta[k][i] = in.theta[i];
  theta[1][4] += (real)0.6;             /* arm 0, joint 5 */
  theta[1][MA_N - 2] += (real)0.6;
  theta[2][3] += (real)0.8;             /* arm 0, joint 4 */
  theta[2][5] -= (real)0.7;             /* arm 0, joint 6 */
  theta[2][MA_N - 1] += (real)0.5;
}

static void test_exact_recovery(void) {
  real theta[3][MA_N], f_h[MA_NU], old[MA_NPAYLOAD];
  const real m = (real)1.8, com[3] = {(real)0.04, (real)-0.03, (real)0.02};
  MA(payload_estimate) est;
  int k, i, rc;
  t_init(&c, &cp);
  poses(theta);
  for (i = 0; i < MA_NPAYLOAD; ++i) old[i] = cp.payload[i];
  /* a wrist bias, which payload_add must subtract */
  for (i = 0; i < MA_NU; ++i) cp.f_h_bias[i] = (real)0.1 * (real)((i % 3) - 1);
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK, "the bias commits");
  CHECK(MA(ctrl_payload_begin)(&c, &t_payload) == MA_CTRL_OK, "begin");
  for (k = 0; k < 3; ++k) {
    synthetic_wrenches(theta[k], m, com, (real)20, k, f_h);
    for (i = 0; i < MA_NU; ++i) f_h[i] += cp.f_h_bias[i];
    CHECK(MA(ctrl_payload_add)(&c, theta[k], f_h) == MA_CTRL_OK, "add pose %d", k);
    CHECK(MA(ctrl_payload_add)(&c, theta[k], f_h) == MA_CTRL_OK, "add pose %d again", k);
  }
  CHECK(t_payload.count == 6 && c.ident == &t_payload, "six samples counted");
  rc = MA(ctrl_payload_end)(&c, &est);
  CHECK(rc == MA_CTRL_OK, "end: rc %d (rank %d, condition %g)", rc, est.rank,
        (double)est.condition);
  CHECK(c.ident == NULL, "end ends the identification");
  CHECK(est.rank == 4 && est.samples == 6, "rank %d samples %d", est.rank, est.samples);
  CHECK(est.condition >= (real)1 && est.condition < (real)MA_PAYLOAD_COND_MAX, "condition %g",
        (double)est.condition);
  CHECK(fabs((double)est.mass - (double)m) < T_TOL * 10, "mass %.12g", (double)est.mass);
  for (i = 0; i < 3; ++i)
    CHECK(fabs((double)est.com[i] - (double)com[i]) < T_TOL * 10, "com[%d] %.12g", i,
          (double)est.com[i]);
  CHECK(est.residual_force < (real)(T_TOL * 100) && est.residual_moment < (real)(T_TOL * 100),
        "residuals %g %g", (double)est.residual_force, (double)est.residual_moment);
  CHECK(fabs((double)c.active.payload[0] - (double)m) < T_TOL * 10, "payload mass written");
  for (i = 0; i < 3; ++i)
    CHECK(fabs((double)c.active.payload[1 + i] - (double)com[i]) < T_TOL * 10, "payload com written");
  for (i = 4; i < MA_NPAYLOAD; ++i)
    CHECK(fabs((double)c.active.payload[i] - (double)old[i] * (double)(m / old[0])) <=
              T_TOL * 10 * fabs((double)old[i]) + 1e-15,
          "inertia entry %d scaled by the mass ratio", i);
  CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_OK, "the identified payload validates");
}

static void test_one_pose_is_not_enough(void) {
  real theta[3][MA_N], f_h[MA_NU], old[MA_NPAYLOAD];
  const real m = (real)2.0, com[3] = {(real)0.05, (real)0.0, (real)-0.02};
  MA(payload_estimate) est;
  int i, rc;
  t_init(&c, &cp);
  poses(theta);
  for (i = 0; i < MA_NPAYLOAD; ++i) old[i] = c.active.payload[i];
  MA(ctrl_payload_begin)(&c, &t_payload);
  synthetic_wrenches(theta[0], m, com, (real)5, 3, f_h);
  for (i = 0; i < 4; ++i) CHECK(MA(ctrl_payload_add)(&c, theta[0], f_h) == MA_CTRL_OK, "add");
  rc = MA(ctrl_payload_end)(&c, &est);
  CHECK(rc == MA_CTRL_ERR_IDENT, "one pose: rc %d", rc);
  CHECK(est.rank == 3, "one pose: rank %d (c along gravity undetermined)", est.rank);
  CHECK(isinf(est.condition), "one pose: condition infinite");
  CHECK(fabs((double)est.mass - (double)m) < T_TOL * 10, "one pose still gives the mass: %g",
        (double)est.mass);
  for (i = 0; i < MA_NPAYLOAD; ++i) CHECK(c.active.payload[i] == old[i], "payload unchanged");
}

static void test_errors(void) {
  real theta[3][MA_N], f_h[MA_NU], bad[MA_N], old[MA_NPAYLOAD];
  const real com[3] = {(real)0.0, (real)0.0, (real)0.0};
  MA(payload_estimate) est;
  int i, k;
  t_init(&c, &cp);
  poses(theta);
  synthetic_wrenches(theta[0], (real)1.5, com, (real)0, 0, f_h);
  CHECK(MA(ctrl_payload_add)(&c, theta[0], f_h) == MA_CTRL_ERR_IDENT, "add before begin");
  CHECK(MA(ctrl_payload_end)(&c, &est) == MA_CTRL_ERR_IDENT, "end before begin");
  CHECK(MA(ctrl_payload_begin)(&c, &t_payload) == MA_CTRL_OK, "begin");
  CHECK(MA(ctrl_payload_end)(&c, NULL) == MA_CTRL_ERR_IDENT, "end without samples");
  MA(ctrl_payload_begin)(&c, &t_payload);
  for (i = 0; i < MA_N; ++i) bad[i] = theta[0][i];
  bad[2] = (real)NAN;
  CHECK(MA(ctrl_payload_add)(&c, bad, f_h) == MA_CTRL_ERR_IDENT, "theta NaN");
  bad[2] = cp.q_max[2] + (real)1;
  CHECK(MA(ctrl_payload_add)(&c, bad, f_h) == MA_CTRL_ERR_IDENT, "theta out of range");
  f_h[3] = (real)INFINITY;
  CHECK(MA(ctrl_payload_add)(&c, theta[0], f_h) == MA_CTRL_ERR_IDENT, "f_h Inf");
  f_h[3] = cp.f_max * (real)2;
  CHECK(MA(ctrl_payload_add)(&c, theta[0], f_h) == MA_CTRL_ERR_IDENT, "f_h beyond f_max");
  CHECK(t_payload.count == 0, "bad samples not counted");
  CHECK(MA(ctrl_payload_add)(NULL, theta[0], f_h) == MA_CTRL_ERR_NULL, "add NULL c");
  CHECK(MA(ctrl_payload_add)(&c, NULL, f_h) == MA_CTRL_ERR_NULL, "add NULL theta");
  CHECK(MA(ctrl_payload_add)(&c, theta[0], NULL) == MA_CTRL_ERR_NULL, "add NULL f_h");
  CHECK(MA(ctrl_payload_begin)(NULL, &t_payload) == MA_CTRL_ERR_NULL, "begin NULL");
  CHECK(MA(ctrl_payload_end)(NULL, &est) == MA_CTRL_ERR_NULL, "end NULL");
  MA(ctrl_payload_end)(&c, NULL);
  /* an unphysical estimate (the object "pulls up": negative mass) is refused */
  for (i = 0; i < MA_NPAYLOAD; ++i) old[i] = c.active.payload[i];
  MA(ctrl_payload_begin)(&c, &t_payload);
  for (k = 0; k < 3; ++k) {
    synthetic_wrenches(theta[k], (real)-1.0, com, (real)0, k, f_h);
    CHECK(MA(ctrl_payload_add)(&c, theta[k], f_h) == MA_CTRL_OK, "add");
  }
  CHECK(MA(ctrl_payload_end)(&c, &est) == MA_CTRL_ERR_PAYLOAD, "negative mass refused");
  CHECK(fabs((double)est.mass + 1.0) < T_TOL * 10, "estimate reported: %g", (double)est.mass);
  for (i = 0; i < MA_NPAYLOAD; ++i) CHECK(c.active.payload[i] == old[i], "payload unchanged");
  /* reset keeps an identification in progress */
  MA(ctrl_payload_begin)(&c, &t_payload);
  synthetic_wrenches(theta[0], (real)1.5, com, (real)0, 0, f_h);
  MA(ctrl_payload_add)(&c, theta[0], f_h);
  MA(ctrl_reset)(&c);
  CHECK(c.ident == &t_payload && t_payload.count == 1, "reset keeps the identification");
  /* the identified payload is used by the step: h_c's f_e changes with the payload */
  {
    ctrl_input in;
    ctrl_output out;
    real h1[MA_NU];
    t_init(&c, &cp);
    MA(ctrl_commit)(&c, &cp);
    t_nominal_input(&c, &in);
    CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_OK, "step");
    for (i = 0; i < MA_NU; ++i) h1[i] = out.h_c[i];
    MA(ctrl_reset)(&c);
    cp.payload[0] *= (real)1.2;
    MA(ctrl_commit)(&c, &cp);
    CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_OK, "step, heavier payload");
    /* f_e = f_a - M_a sdot_a - N_a, N_a's force part -m g: f_e,z changes by 0.2 m g_z */
    CHECK(fabs((double)(out.h_c[2] - h1[2]) - 0.2 / 1.2 * (double)cp.payload[0] * (double)g_world[2]) <
              1e3 * T_TOL,
          "f_e z shifts by 0.2 m g: %g", (double)(out.h_c[2] - h1[2]));
  }
}

int main(void) {
  test_exact_recovery();
  test_one_pose_is_not_enough();
  test_errors();
  return t_report("test_payload");
}
