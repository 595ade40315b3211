/* test_sensor.c: the wrist-wrench chain before the sensor map, and the default torque limits.
 *  - the first-order low-pass filter: the step response is the documented difference equation
 *    y_k = y_{k-1} + a (x_k - y_{k-1}), a = 1 - exp(-2 pi f_c dt), exactly (to a few ulps);
 *    the first sample after reset initialises y to x; cutoff 0 passes x through; per-component
 *    cutoffs; ctrl_reset clears the state; the state does not move on a faulted step; the
 *    measured h_c is the sensor map of the filtered wrench;
 *  - bias: subtracted from the raw wrench before the filter; validation (ERR_BIAS);
 *  - filter validation (ERR_FILTER): negative, NaN, Inf, above 1 / (2 dt);
 *  - the tare routine: mean of N samples of raw - expected, bias in the raw input removed after
 *    the tare, NULL expected = 0, errors (no begin, no samples, bad sample, mean beyond f_max);
 *  - default tau_max = the generated <PREFIX>_TAU_MAX (500 where that is 1e9);
 *  - default qd_max = the generated <PREFIX>_QD_MAX (20 where that is 1e9). */
#include "test_util.h"

static controller c;
static ctrl_params cp;
static ctrl_input in;
static ctrl_output out;
static MA(step_work) w2;
static real terms2[MA_DIM(NTERMS)];

#if MA_DIM(SINGLE_PRECISION)
#define ULP_TOL 1e-5
#else
#define ULP_TOL 1e-13
#endif

static void fresh(void) {
  t_init(&c, &cp);
  MA(ctrl_commit)(&c, &cp);
  t_nominal_input(&c, &in);
}

static real coeff(real fc, real dt) { /* the documented a = 1 - exp(-2 pi fc dt) */
  return (real)(1.0 - exp(-2.0 * 3.141592653589793 * (double)fc * (double)dt));
}

static int close_to(real got, double want, double scale) {
  return fabs((double)got - want) <= ULP_TOL * (scale > 1.0 ? scale : 1.0);
}

/* h_c of the sensor map evaluated on the wrench y (what ctrl_step must give). */
static void expected_h(const real *y, real *h) {
  real z[MA_NU], R_a[9], u[MA_NU], w[MA_R];
  MA(measure)(in.theta, in.dtheta, y, in.du_d, cp.payload, z, R_a, u, h, w, terms2, &w2);
}

static void test_step_response(void) {
  const real fc = (real)5.0, dt = (real)0.007;
  double a, y[MA_NU];
  real x0[MA_NU], x1[MA_NU], h[MA_NU];
  int k, i, ok = 1;
  fresh();
  cp.dt = dt;
  for (i = 0; i < MA_NU; ++i) cp.f_h_cutoff[i] = fc;
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK, "5 Hz cutoff validates");
  a = (double)coeff(fc, dt);
  CHECK(a > 0.19 && a < 0.20, "a = 1 - exp(-2 pi 5 0.007) = 0.1973 (got %g)", a);
  for (i = 0; i < MA_NU; ++i) {
    x0[i] = (real)(i % 5) - (real)2;
    x1[i] = x0[i] + (real)10 * (real)((i % 3) - 1) + (real)3;
    in.f_h[i] = x0[i];
  }
  /* first step after init: y = x, no transient */
  CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_OK, "step");
  for (i = 0; i < MA_NU; ++i) {
    CHECK(out.f_h[i] == x0[i] && c.f_h_filtered[i] == x0[i], "first sample initialises y = x");
    y[i] = (double)x0[i];
  }
  CHECK(c.filter_primed == 1, "primed");
  /* a step of the input: y_k = y_{k-1} + a (x_k - y_{k-1}) for 60 steps */
  for (i = 0; i < MA_NU; ++i) in.f_h[i] = x1[i];
  for (k = 0; k < 60; ++k) {
    CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_OK, "step %d", k);
    for (i = 0; i < MA_NU; ++i) {
      y[i] = y[i] + a * ((double)x1[i] - y[i]);
      if (!close_to(out.f_h[i], y[i], fabs(y[i]))) {
        ok = 0;
        CHECK(0, "step %d comp %d: y %.17g, difference equation %.17g", k, i,
              (double)out.f_h[i], y[i]);
      }
    }
    if (k == 0) {
      /* the closed form after one step: y_1 = x0 + a (x1 - x0) */
      for (i = 0; i < MA_NU; ++i)
        CHECK(close_to(out.f_h[i], (double)x0[i] + a * ((double)x1[i] - (double)x0[i]), 10.0),
              "y_1 closed form");
      /* the law sees the filtered wrench: h_c = sensor map (filtered) */
      expected_h(out.f_h, h);
      CHECK(t_rel_err(out.h_c, h, MA_NU, 1.0) < T_TOL, "h_c from the filtered wrench (%g)",
            t_rel_err(out.h_c, h, MA_NU, 1.0));
    }
  }
  CHECK(ok, "the step response follows the difference equation");
  /* after 60 steps (0.42 s, 13 time constants) within 1e-5 of the input */
  for (i = 0; i < MA_NU; ++i)
    CHECK(fabs((double)out.f_h[i] - (double)x1[i]) < 1e-4 * (1 + fabs((double)x1[i])),
          "converged");
  /* reset clears the state: the next sample initialises again */
  MA(ctrl_reset)(&c);
  CHECK(c.filter_primed == 0, "reset unprimes");
  for (i = 0; i < MA_NU; ++i) CHECK(c.f_h_filtered[i] == (real)0, "reset clears y");
  for (i = 0; i < MA_NU; ++i) in.f_h[i] = x0[i];
  CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_OK, "step after reset");
  for (i = 0; i < MA_NU; ++i) CHECK(out.f_h[i] == x0[i], "after reset: y = x, no transient");
}

static void test_per_component_and_off(void) {
  real x0[MA_NU];
  int i;
  double a = (double)coeff((real)20, (real)0.007);
  fresh();
  for (i = 0; i < MA_NU; ++i) cp.f_h_cutoff[i] = (i % 2) ? (real)20 : (real)0; /* odd only */
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK, "mixed cutoffs validate");
  for (i = 0; i < MA_NU; ++i) x0[i] = in.f_h[i];
  CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_OK, "step");
  for (i = 0; i < MA_NU; ++i) in.f_h[i] = x0[i] + (real)4;
  CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_OK, "step");
  for (i = 0; i < MA_NU; ++i) {
    if (i % 2)
      CHECK(close_to(out.f_h[i], (double)x0[i] + a * 4.0, 10.0), "filtered comp %d", i);
    else
      CHECK(out.f_h[i] == in.f_h[i], "cutoff 0: comp %d passes through", i);
  }
  /* defaults: off everywhere, f_h used as given */
  fresh();
  CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_OK, "step");
  for (i = 0; i < MA_NU; ++i) in.f_h[i] += (real)7;
  CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_OK, "step");
  for (i = 0; i < MA_NU; ++i) CHECK(out.f_h[i] == in.f_h[i], "default: unfiltered");
}

static void test_fault_does_not_move_the_filter(void) {
  real y[MA_NU];
  int i;
  fresh();
  for (i = 0; i < MA_NU; ++i) cp.f_h_cutoff[i] = (real)10;
  MA(ctrl_commit)(&c, &cp);
  CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_OK, "step");
  for (i = 0; i < MA_NU; ++i) y[i] = c.f_h_filtered[i];
  in.z_d[0] = (real)NAN; /* a reference fault */
  for (i = 0; i < MA_NU; ++i) in.f_h[i] += (real)50;
  CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_FAULT, "faulted step");
  for (i = 0; i < MA_NU; ++i) CHECK(c.f_h_filtered[i] == y[i], "filter state unchanged on a fault");
  CHECK(t_all_finite(out.tau, MA_N), "finite torque");
  /* reset, then the first step re-initialises to the (new) input */
  MA(ctrl_reset)(&c);
  in.z_d[0] = (real)0.01;
  CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_OK, "step after reset");
  for (i = 0; i < MA_NU; ++i) CHECK(out.f_h[i] == in.f_h[i], "re-initialised after reset");
}

static void test_bias(void) {
  real b[MA_NU], x0[MA_NU], h[MA_NU];
  int i;
  fresh();
  for (i = 0; i < MA_NU; ++i) {
    b[i] = (real)((i % 6) < 3 ? 1.0 : 0.1) * (real)((i % 2) ? -1 : 1);
    cp.f_h_bias[i] = b[i];
    x0[i] = in.f_h[i];
    in.f_h[i] = x0[i] + b[i]; /* a biased sensor */
  }
  CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK, "bias validates");
  CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_OK, "step");
  for (i = 0; i < MA_NU; ++i)
    CHECK(close_to(out.f_h[i], (double)x0[i], 10.0), "raw - bias, comp %d", i);
  expected_h(x0, h);
  CHECK(t_rel_err(out.h_c, h, MA_NU, 1.0) < T_TOL, "h_c of the unbiased wrench");
  /* bias then filter: y_1 = (x0) + a ((x1 - b) - x0) */
  for (i = 0; i < MA_NU; ++i) cp.f_h_cutoff[i] = (real)3;
  MA(ctrl_commit)(&c, &cp);
  MA(ctrl_reset)(&c);
  CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_OK, "step");
  for (i = 0; i < MA_NU; ++i) in.f_h[i] += (real)2;
  CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_OK, "step");
  for (i = 0; i < MA_NU; ++i)
    CHECK(close_to(out.f_h[i], (double)x0[i] + (double)coeff((real)3, cp.dt) * 2.0, 10.0),
          "bias subtracted before the filter, comp %d", i);
  /* validation */
  {
    const real bad[4] = {(real)NAN, (real)INFINITY, (real)-INFINITY, (real)5001};
    int k;
    for (k = 0; k < 4; ++k) {
      for (i = 0; i < MA_NU; i += MA_NU - 1) {
        fresh();
        cp.f_h_bias[i] = bad[k];
        CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_ERR_BIAS, "bad bias %g rejected",
              (double)bad[k]);
      }
    }
    fresh();
    cp.f_h_bias[0] = cp.f_max;
    cp.f_h_bias[1] = -cp.f_max;
    CHECK(MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK, "|bias| = f_max accepted");
    /* a NaN bias is an invalid parameter, never a NaN torque */
    cp.f_h_bias[2] = (real)NAN;
    MA(ctrl_commit)(&c, &cp);
    CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_FAULT && out.fault == MA_CTRL_FAULT_PARAMS,
          "NaN bias at step time: parameter fault");
    CHECK(t_all_finite(out.tau, MA_N) && (out.status & MA_CTRL_HOLD), "gravity hold");
  }
}

static void test_filter_validation(void) {
  const real bad[4] = {(real)-1, (real)NAN, (real)INFINITY, (real)-INFINITY};
  int k, i;
  for (k = 0; k < 4; ++k) {
    for (i = 0; i < MA_NU; i += MA_NU - 1) {
      fresh();
      cp.f_h_cutoff[i] = bad[k];
      CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_ERR_FILTER, "bad cutoff %g rejected",
            (double)bad[k]);
    }
  }
  fresh();
  cp.f_h_cutoff[3] = (real)0.5 / cp.dt; /* Nyquist: accepted */
  CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_OK, "cutoff at 1 / (2 dt) accepted");
  cp.f_h_cutoff[3] = (real)0.51 / cp.dt;
  CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_ERR_FILTER, "cutoff above 1 / (2 dt) rejected");
  cp.dt = (real)0.001; /* the same cutoff is below Nyquist at 1 kHz */
  CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_OK, "cutoff valid at a shorter period");
  fresh();
  cp.f_h_cutoff[0] = (real)1e-30; /* tiny but valid: a = 0 or nearly, y holds */
  CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_OK, "tiny cutoff accepted");
}

static void test_tare(void) {
  real b[MA_NU], expected[MA_NU], raw[MA_NU], x0[MA_NU];
  double mean[MA_NU];
  int i, k;
  const int n = 50;
  fresh();
  for (i = 0; i < MA_NU; ++i) {
    b[i] = (real)0.7 * (real)((i % 4) - 1.5);
    expected[i] = (real)(i % 3) - (real)1;
    mean[i] = 0.0;
    x0[i] = in.f_h[i];
  }
  /* errors first */
  CHECK(MA(ctrl_tare_add)(&c, x0, NULL) == MA_CTRL_ERR_TARE, "add without begin");
  CHECK(MA(ctrl_tare_end)(&c) == MA_CTRL_ERR_TARE, "end without begin");
  CHECK(MA(ctrl_tare_begin)(&c, &t_tare) == MA_CTRL_OK, "begin");
  CHECK(MA(ctrl_tare_end)(&c) == MA_CTRL_ERR_TARE, "end with no samples");
  CHECK(c.tare == NULL, "end ends the tare");
  for (i = 0; i < MA_NU; ++i) CHECK(c.active.f_h_bias[i] == (real)0, "bias unchanged after an error");
  CHECK(MA(ctrl_tare_begin)(NULL, &t_tare) == MA_CTRL_ERR_NULL && MA(ctrl_tare_end)(NULL) ==
        MA_CTRL_ERR_NULL && MA(ctrl_tare_add)(NULL, x0, NULL) == MA_CTRL_ERR_NULL &&
        MA(ctrl_tare_add)(&c, NULL, NULL) == MA_CTRL_ERR_NULL, "NULL");
  /* N samples of raw = expected + bias + zero-mean "noise": the mean is the bias */
  CHECK(MA(ctrl_tare_begin)(&c, &t_tare) == MA_CTRL_OK, "begin");
  for (k = 0; k < n; ++k) {
    for (i = 0; i < MA_NU; ++i) {
      real noise = (real)0.3 * (real)(((k * 7 + i * 3) % 11) - 5);
      raw[i] = expected[i] + b[i] + noise;
      mean[i] += ((double)raw[i] - (double)expected[i]) / n;
    }
    CHECK(MA(ctrl_tare_add)(&c, raw, expected) == MA_CTRL_OK, "add %d", k);
    if (k == 10) { /* a bad sample is refused and not counted */
      real saved = raw[3];
      raw[3] = (real)NAN;
      CHECK(MA(ctrl_tare_add)(&c, raw, expected) == MA_CTRL_ERR_TARE, "NaN sample refused");
      raw[3] = cp.f_max * (real)2;
      CHECK(MA(ctrl_tare_add)(&c, raw, expected) == MA_CTRL_ERR_TARE, "huge sample refused");
      raw[3] = saved;
      expected[5] = (real)INFINITY;
      CHECK(MA(ctrl_tare_add)(&c, raw, expected) == MA_CTRL_ERR_TARE, "Inf expected refused");
      expected[5] = (real)(5 % 3) - (real)1;
    }
  }
  CHECK(t_tare.count == n, "count %d", t_tare.count);
  CHECK(MA(ctrl_tare_end)(&c) == MA_CTRL_OK, "end");
  for (i = 0; i < MA_NU; ++i)
    CHECK(close_to(c.active.f_h_bias[i], mean[i], 100.0), "bias = mean, comp %d: %g vs %g", i,
          (double)c.active.f_h_bias[i], mean[i]);
  MA(ctrl_params_get)(&c, &cp); /* the tared bias into the caller's parameters */
  CHECK(cp.f_h_bias[0] == c.active.f_h_bias[0] && MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK,
        "tared bias validates");
  /* the bias in the raw input is removed after the tare */
  for (i = 0; i < MA_NU; ++i) in.f_h[i] = x0[i] + (real)mean[i];
  CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_OK, "step");
  for (i = 0; i < MA_NU; ++i)
    CHECK(close_to(out.f_h[i], (double)x0[i], 100.0), "bias removed, comp %d", i);
  /* expected NULL = zeros; a mean beyond f_max: ERR_BIAS and the bias is kept */
  CHECK(MA(ctrl_tare_begin)(&c, &t_tare) == MA_CTRL_OK, "begin");
  for (i = 0; i < MA_NU; ++i) raw[i] = (real)2;
  CHECK(MA(ctrl_tare_add)(&c, raw, NULL) == MA_CTRL_OK, "add, NULL expected");
  CHECK(MA(ctrl_tare_end)(&c) == MA_CTRL_OK, "end");
  for (i = 0; i < MA_NU; ++i) CHECK(c.active.f_h_bias[i] == (real)2, "NULL expected reads as 0");
  CHECK(MA(ctrl_tare_begin)(&c, &t_tare) == MA_CTRL_OK, "begin");
  for (i = 0; i < MA_NU; ++i) {
    raw[i] = cp.f_max;
    expected[i] = -cp.f_max; /* raw - expected = 2 f_max */
  }
  CHECK(MA(ctrl_tare_add)(&c, raw, expected) == MA_CTRL_OK, "add");
  CHECK(MA(ctrl_tare_end)(&c) == MA_CTRL_ERR_BIAS, "mean beyond f_max: ERR_BIAS");
  for (i = 0; i < MA_NU; ++i) CHECK(c.active.f_h_bias[i] == (real)2, "bias kept after ERR_BIAS");
  /* a tare re-primes the filter; ctrl_reset keeps a tare in progress and the bias */
  MA(ctrl_params_get)(&c, &cp);
  for (i = 0; i < MA_NU; ++i) cp.f_h_cutoff[i] = (real)5;
  MA(ctrl_commit)(&c, &cp);
  CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_OK && c.filter_primed, "primed");
  CHECK(MA(ctrl_tare_begin)(&c, &t_tare) == MA_CTRL_OK, "begin");
  CHECK(MA(ctrl_tare_add)(&c, raw, NULL) == MA_CTRL_OK, "add");
  MA(ctrl_reset)(&c);
  CHECK(c.tare == &t_tare && t_tare.count == 1, "reset keeps the tare in progress");
  CHECK(c.active.f_h_bias[0] == (real)2, "reset keeps the bias");
  CHECK(MA(ctrl_step)(&c, &in, &out) == MA_CTRL_OK && c.filter_primed, "primed");
  CHECK(MA(ctrl_tare_end)(&c) == MA_CTRL_OK && c.filter_primed == 0, "tare end re-primes");
  /* init: no tare in progress */
  t_init(&c, &cp);
  CHECK(c.tare == NULL, "init: no tare");
}

static void test_default_tau_max(void) {
  static const real lim[MA_N] = MA_DIM(TAU_MAX);
  int i;
  fresh();
  for (i = 0; i < MA_N; ++i) {
    real want = lim[i] < (real)1e9 ? lim[i] : (real)500;
    CHECK(cp.tau_max[i] == want, "tau_max[%d] = %g, generated limit %g", i, (double)cp.tau_max[i],
          (double)lim[i]);
  }
#if defined(DUAL_PUMA560_ROD_TAU_MAX)
  /* the committed PUMA 560 folder: the preset's effort values */
  {
    static const double puma[6] = {97.6, 186.4, 89.4, 24.2, 20.1, 21.3};
    for (i = 0; i < MA_N; ++i)
      CHECK(fabs((double)cp.tau_max[i] - puma[i % 6]) < 1e-5 * puma[i % 6], "PUMA joint %d", i);
  }
#endif
  CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_OK, "defaults validate");
}

static void test_default_qd_max(void) {
  static const real lim[MA_N] = MA_DIM(QD_MAX);
  int i;
  fresh();
  for (i = 0; i < MA_N; ++i) {
    real want = lim[i] < (real)1e9 ? lim[i] : (real)20;
    CHECK(cp.qd_max[i] == want, "qd_max[%d] = %g, generated limit %g", i, (double)cp.qd_max[i],
          (double)lim[i]);
  }
  CHECK(MA(ctrl_validate)(&cp) == MA_CTRL_OK, "defaults validate");
}

int main(void) {
  test_step_response();
  test_per_component_and_off();
  test_fault_does_not_move_the_filter();
  test_bias();
  test_filter_validation();
  test_tare();
  test_default_tau_max();
  test_default_qd_max();
  return t_report("test_sensor");
}
