/* test_numerics.c: the runtime's numerical guards (issue 14).
 *  - damping: ctrl_damping_min() is positive and below the default; ctrl_validate refuses a
 *    damping below it and accepts it; at an exactly singular wrist (joint 5 at 0, PUMA-like
 *    arms) the damped step at the bound gives a finite torque and no fault; with a tiny damping
 *    committed anyway (1e-20, refused) the step refuses to run the law (FAULT_PARAMS) and
 *    still holds;
 *  - bad parameters committed (tau_max = -INF, a NaN gain, a bad rotation: refused) or a
 *    controller never committed (zeroed memory): the step faults with MA_CTRL_FAULT_PARAMS and
 *    outputs a finite gravity hold within the model's own torque limits;
 *  - the orientation error near pi: the position term tau_p (tau_pm less L) is linear in the
 *    rotation error, so an object rotation error of pi - d about z gives
 *    tau_p(d) = (pi - d) / (pi - d_ref) * tau_p(d_ref); checked for d down to 1e-9 (double) / 1e-5 (float, where the sign of a
 *    rotation within ~1e-6 of pi is below rounding), and |tau_p| at d = 0 exactly. */
#include "test_util.h"

static controller c;
static ctrl_params cp;
static ctrl_input in;
static ctrl_output out;
static const real tau_limit[MA_N] = MA_DIM(TAU_MAX);

static void rodrigues(const real *phi, real *R) { /* column-major */
  double t = sqrt((double)(phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2]));
  double k[3] = {0, 0, 1}, s, cth, v;
  int i, j;
  if (t > 0) for (i = 0; i < 3; ++i) k[i] = (double)phi[i] / t;
  s = sin(t);
  cth = cos(t);
  v = 1 - cth;
  for (j = 0; j < 3; ++j)
    for (i = 0; i < 3; ++i) {
      double e = v * k[i] * k[j] + (i == j ? cth : 0.0);
      int m = 3 - i - j; /* the third index when i != j */
      if (i != j) e += ((j == (i + 1) % 3) ? -1.0 : 1.0) * s * k[m];
      R[i + 3 * j] = (real)e;
    }
}

/* log of a rotation whose angle is below pi - 0.1 (asserted): the plain formula suffices */
static void log_plain(const double *R, double *phi) {
  double c2 = 0.5 * (R[0] + R[4] + R[8] - 1.0), t, s;
  t = acos(c2 > 1 ? 1 : (c2 < -1 ? -1 : c2));
  CHECK(t < 3.04, "test set-up: desired rotation angle %g too close to pi", t);
  s = sin(t);
  phi[0] = (t < 1e-12 ? 0.5 : 0.5 * t / s) * (R[5] - R[7]);
  phi[1] = (t < 1e-12 ? 0.5 : 0.5 * t / s) * (R[6] - R[2]);
  phi[2] = (t < 1e-12 ? 0.5 : 0.5 * t / s) * (R[1] - R[3]);
}

static void fresh(void) {
  t_init(&c, &cp);
  MA(ctrl_commit)(&c, &cp);
  t_nominal_input(&c, &in);
}

static int hold_ok(const char *what) {
  int i, ok = t_all_finite(out.tau, MA_N) && (out.status & MA_CTRL_HOLD);
  for (i = 0; i < MA_N; ++i) {
    real lim = tau_limit[i] < (real)1e9 ? tau_limit[i] : (real)500;
    if (!(fabs((double)out.tau[i]) <= (double)lim)) ok = 0;
  }
  CHECK(ok, "%s: finite gravity hold within the model's limits (status %u)", what, out.status);
  return ok;
}

static void test_damping(void) {
  const real dmin = MA(ctrl_damping_min)();
  int rc;
  CHECK(isfinite(dmin) && dmin > (real)0 && dmin < (real)0.05, "damping_min %g", (double)dmin);
  fresh();
  cp.damping = dmin * (real)0.5;
  CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_ERR_SINGULAR, "damping below the bound refused");
  cp.damping = dmin;
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK, "damping at the bound accepted");
  if (MA_N >= 6 && cp.q_min[4] < (real)0 && cp.q_max[4] > (real)0) {
    cp.manipulability_min = (real)1e3; /* always the damped inverse */
    in.theta[4] = (real)0;            /* wrist axes 4 and 6 aligned: J exactly singular */
    MA(ctrl_commit)(&c, &cp);
    rc = MA(ctrl_step)(&c, &in, &out);
    CHECK(rc == MA_CTRL_OK && (out.status & MA_CTRL_DAMPED) && t_all_finite(out.tau, MA_N),
          "singular wrist at damping_min: rc %d fault %d status %u", rc, out.fault, out.status);
    MA(ctrl_reset)(&c);
    cp.damping = (real)1e-20;
    MA(ctrl_commit)(&c, &cp);
    rc = MA(ctrl_step)(&c, &in, &out);
    CHECK(rc == MA_CTRL_FAULT && out.fault == MA_CTRL_FAULT_PARAMS,
          "damping 1e-20 never reaches the law: rc %d fault %d", rc, out.fault);
    hold_ok("damping 1e-20 at a singular wrist");
  }
}

static void test_unvalidated(void) {
  int rc, i;
  fresh();
  CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_OK, "defaults valid");
  cp.tau_max[0] = (real)-INFINITY;
  MA(ctrl_commit)(&c, &cp);
  rc = MA(ctrl_step)(&c, &in, &out);
  CHECK(rc == MA_CTRL_FAULT && out.fault == MA_CTRL_FAULT_PARAMS, "tau_max -inf: rc %d fault %d",
        rc, out.fault);
  hold_ok("tau_max -inf after validate");
  cp.tau_max[0] = (real)100;
  MA(ctrl_commit)(&c, &cp);
  rc = MA(ctrl_step)(&c, &in, &out);
  CHECK(rc == MA_CTRL_FAULT && out.fault == MA_CTRL_FAULT_PARAMS, "the fault latches");
  MA(ctrl_reset)(&c);
  CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_OK, "valid again after the fix and a reset");
  fresh();
  cp.kp[0] = (real)NAN;
  MA(ctrl_commit)(&c, &cp);
  CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_FAULT && out.fault == MA_CTRL_FAULT_PARAMS,
        "NaN gain");
  hold_ok("NaN gain");
  fresh();
  cp.R_e[0] = (real)2;
  MA(ctrl_commit)(&c, &cp);
  CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_FAULT && out.fault == MA_CTRL_FAULT_PARAMS,
        "R_e not a rotation");
  fresh();
  for (i = 0; i < MA_NPAYLOAD; ++i) cp.payload[i] = (real)NAN;
  cp.hold_damping = (real)-1;
  MA(ctrl_commit)(&c, &cp);
  CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_FAULT && out.fault == MA_CTRL_FAULT_PARAMS,
        "NaN payload");
  hold_ok("NaN payload and negative hold damping: the hold uses the model's defaults");
  /* a struct never initialised or validated: zeroed memory (dt = 0 is invalid) */
  memset(&c, 0, sizeof c);
  CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_FAULT && out.fault == MA_CTRL_FAULT_PARAMS,
        "zeroed controller");
  CHECK(t_all_finite(out.tau, MA_N), "zeroed controller: finite torque");
}

/* tau_p for an object rotation error of angle pi - d about world z (everything else zero) */
static void tau_p_at(double d, real *tau_p) {
  real z[MA_NU], R_a[9], u[MA_NU], h[MA_NU], w[MA_R], Rc[9], Rz[9], phi_z[3], tau_m[MA_N];
  double Rd[9], phi_d[3];
  int i, j, m, rc;
  fresh();
  for (i = 0; i < MA_NU; ++i) cp.kd[i] = cp.kf[i] = cp.ki[i] = cp.kv[i] = (real)0;
  for (i = 0; i < MA_N; ++i) {
    in.dtheta[i] = (real)0;
    cp.tau_max[i] = (real)MA_PARAM_MAX; /* no saturation */
  }
  for (i = 0; i < MA_NU; ++i) in.u_d[i] = in.du_d[i] = in.h_d[i] = (real)0;
  MA(measure)(in.theta, in.dtheta, in.f_h, in.du_d, cp.payload, z, R_a, u, h, w, c.scratch->terms, &c.scratch->work);
  for (i = 0; i < MA_NU; ++i) in.z_d[i] = z[i];
  rodrigues(z + 3, Rc);
  phi_z[0] = phi_z[1] = (real)0;
  phi_z[2] = (real)(3.14159265358979323846 - d);
  rodrigues(phi_z, Rz);
  for (j = 0; j < 3; ++j)
    for (i = 0; i < 3; ++i) {
      double acc = 0;
      for (m = 0; m < 3; ++m) acc += (double)Rz[i + 3 * m] * (double)Rc[m + 3 * j];
      Rd[i + 3 * j] = acc;
    }
  log_plain(Rd, phi_d);
  for (i = 0; i < 3; ++i) in.z_d[3 + i] = (real)phi_d[i];
  MA(ctrl_commit)(&c, &cp);
  rc = MA(ctrl_step)(&c, &in, &out);
  CHECK(rc == MA_CTRL_OK, "near-pi step (d = %g): rc %d fault %d", d, rc, out.fault);
  /* tau_p = tau_pm - tau_m, tau_m = L: control at x_p = x_f = 0 on the same step terms */
  MA(control)(c.scratch->terms, NULL, NULL, NULL, cp.payload, tau_m, NULL, &c.scratch->work);
  for (i = 0; i < MA_N; ++i) tau_p[i] = out.tau_pm[i] - tau_m[i];
}

static void test_near_pi(void) {
#if MA_DIM(SINGLE_PRECISION)
  const double ds[] = {1e-2, 1e-3, 1e-4, 1e-5};
#else
  const double ds[] = {1e-2, 1e-4, 1e-6, 1e-7, 1e-9};
#endif
  const double d_ref = 0.3;
  real ref[MA_N], got[MA_N], scaled[MA_N], at_pi[MA_N];
  double n_ref = 0, n_pi = 0;
  int i, k;
  tau_p_at(d_ref, ref);
  for (i = 0; i < MA_N; ++i) n_ref += (double)ref[i] * (double)ref[i];
  CHECK(n_ref > 1.0, "near pi: a sizeable reference torque (|tau_p| %g)", sqrt(n_ref));
  for (k = 0; k < (int)(sizeof ds / sizeof ds[0]); ++k) {
    double e;
    tau_p_at(ds[k], got);
    for (i = 0; i < MA_N; ++i)
      scaled[i] = (real)((3.14159265358979323846 - ds[k]) / (3.14159265358979323846 - d_ref) *
                         (double)ref[i]);
    e = t_rel_err(got, scaled, MA_N, 1.0);
    printf("near pi: d = %.0e  tau_p relative error %.2e\n", ds[k], e);
    CHECK(e < T_TOL, "rotation error of pi - %g: tau_p relative error %g", ds[k], e);
  }
  tau_p_at(0.0, at_pi); /* exactly pi: either sign of the axis is right, the size is fixed */
  for (i = 0; i < MA_N; ++i) n_pi += (double)at_pi[i] * (double)at_pi[i];
  CHECK(fabs(sqrt(n_pi) / sqrt(n_ref) - 3.14159265358979323846 / (3.14159265358979323846 - d_ref))
            < T_TOL, "exactly pi: |tau_p| %g", sqrt(n_pi));
}

int main(void) {
  test_damping();
  test_unvalidated();
  test_near_pi();
  return t_report("test_numerics");
}
