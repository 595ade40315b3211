/* fuzz_step.c: seeded random driver of ctrl_step (no libFuzzer needed).
 *
 *   fuzz_step [STEPS (default 100000)] [SEED (default 1)]
 *
 * Each step draws a joint state (inside and outside the joint ranges, near singular wrists),
 * wrist wrenches and references, then corrupts 40 % of the steps with NaN, +-Inf, huge,
 * denormal, just-out-of-range or random-magnitude values in random entries. Now and then the
 * parameters are perturbed: valid perturbations (gains, limits, thresholds, dt, selections,
 * a random contact frame, wrist-sensor bias and low-pass cutoffs, the payload), or an invalid
 * value, which ctrl_commit must refuse (the runtime is then still stepped: it must still
 * give a finite torque); the public state (the integral, the filter state) is sometimes scribbled on, and a
 * tare over a few (sometimes corrupted) samples and a payload identification over random
 * samples are run now and then (an accepted payload must validate). Faulted controllers are
 * reset at random.
 *
 * Asserts, at every step: every torque finite; |tau_j| <= tau_max_j whenever the parameters
 * validate; rc == OK exactly when no fault is latched; the HOLD / ZERO flags exactly when
 * faulted. Run under ASan + UBSan in CI (-DMULTIARM_SANITIZE=ON). Exit status 1 on a violation. */
#include "test_util.h"

#include <stdlib.h>

static unsigned long long rng_state = 0x9E3779B97F4A7C15ull;

static unsigned long long next_u64(void) { /* xorshift64* */
  rng_state ^= rng_state >> 12;
  rng_state ^= rng_state << 25;
  rng_state ^= rng_state >> 27;
  return rng_state * 2685821657736338717ull;
}

static double unif(void) { return (double)(next_u64() >> 11) * (1.0 / 9007199254740992.0); }
static double unif_ab(double a, double b) { return a + (b - a) * unif(); }
static int coin(double p) { return unif() < p; }
static int pick(int n) { return (int)(next_u64() % (unsigned long long)n); }
static double normal(void) { /* Box-Muller */
  double u = unif() + 1e-300, v = unif();
  return sqrt(-2.0 * log(u)) * cos(6.283185307179586 * v);
}

static controller c;
static ctrl_params cp;
static ctrl_input in;
static ctrl_output out;
static real z0[MA_NU];

static real special(real limit) {
  switch (pick(11)) {
    case 0: return (real)NAN;
    case 1: return (real)INFINITY;
    case 2: return (real)-INFINITY;
    case 3: return (real)((double)T_REAL_MAX * unif());
    case 4: return -(real)((double)T_REAL_MAX * unif());
    case 5: return (real)((double)T_REAL_MIN * unif()); /* denormal */
    case 6: return -(real)((double)T_REAL_MIN / 3);
    case 7: return limit * (real)1.0001;
    case 8: return -limit * (real)1.0001;
    case 9: return (real)1e30;
    default: { /* random magnitude, 1e-30 .. 1e30 */
      double e = unif_ab(-30.0, 30.0);
      return (real)((coin(0.5) ? 1.0 : -1.0) * pow(10.0, e));
    }
  }
}

static void random_rotation(real *R) {
  double phi[3], t, k[9], kk;
  int i, j, m;
  for (i = 0; i < 3; ++i) phi[i] = normal();
  t = sqrt(phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2]) + 1e-12;
  for (i = 0; i < 3; ++i) phi[i] = phi[i] / t * unif_ab(0.0, 3.1);
  t = sqrt(phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2]) + 1e-12;
  k[0] = 0; k[1] = phi[2] / t; k[2] = -phi[1] / t;
  k[3] = -phi[2] / t; k[4] = 0; k[5] = phi[0] / t;
  k[6] = phi[1] / t; k[7] = -phi[0] / t; k[8] = 0;
  for (j = 0; j < 3; ++j)
    for (i = 0; i < 3; ++i) {
      for (kk = 0, m = 0; m < 3; ++m) kk += k[i + 3 * m] * k[m + 3 * j];
      R[i + 3 * j] = (real)((i == j ? 1.0 : 0.0) + sin(t) * k[i + 3 * j] + (1 - cos(t)) * kk);
    }
}

/* Returns 1 when the perturbation is meant to be valid. */
static int perturb_params(void) {
  int i;
  t_init(&c, &cp);
  if (coin(0.8)) {
    for (i = 0; i < MA_NU; ++i) {
      cp.kp[i] *= (real)unif_ab(0, 3);
      cp.kd[i] *= (real)unif_ab(0, 3);
      cp.kf[i] *= (real)unif_ab(0, 3);
      cp.ki[i] *= (real)unif_ab(0, 3);
      cp.kv[i] = (real)unif_ab(0, 10);
      cp.integral_max[i] = (real)pow(10.0, unif_ab(-4, 2));
    }
    for (i = 0; i < MA_N; ++i) cp.tau_max[i] = (real)pow(10.0, unif_ab(-2, 3.5));
    if (coin(0.5))
      for (i = 0; i < MA_N; ++i) cp.tau_max[i] = (real)1e4;
    for (i = 0; i < 6; ++i) cp.s_e[i] = pick(2);
    for (i = 0; i < MA_NU - 6; ++i) cp.s_i[i] = pick(2);
    if (coin(0.5)) random_rotation(cp.R_e);
    cp.dt = (real)unif_ab(1e-4, 0.05);
    cp.manipulability_min = coin(0.2) ? (real)1e6 : (real)unif_ab(0, 0.05);
    cp.damping = (real)pow(10.0, unif_ab(-4, 0));
    cp.hold_damping = (real)unif_ab(0, 20);
    cp.qd_max[pick(MA_N)] = (real)unif_ab(1, 50);
    cp.f_max = (real)pow(10.0, unif_ab(2, 5));
    cp.ref_max = (real)pow(10.0, unif_ab(2, 8));
    for (i = 0; i < MA_NU; ++i) {
      cp.f_h_bias[i] = coin(0.5) ? (real)0 : (real)(2.0 * normal());
      /* 0 (off), or up to the Nyquist frequency 1 / (2 dt) */
      cp.f_h_cutoff[i] = coin(0.3) ? (real)0 : (real)(unif() * 0.5) / cp.dt;
    }
    /* a payload: mass x 0.2 .. 5, centre of mass up to 0.3 m, inertia scaled */
    if (coin(0.5)) {
      real s_m = (real)unif_ab(0.2, 5.0);
      cp.payload[0] *= s_m;
      for (i = 1; i < 4; ++i) cp.payload[i] = (real)(0.1 * normal());
      for (i = 4; i < MA_NPAYLOAD; ++i) cp.payload[i] *= s_m;
    }
    /* the null-space posture term, on in half the draws */
    if (coin(0.5)) {
      for (i = 0; i < MA_N; ++i) {
        cp.ns_kp[i] = (real)unif_ab(0, 400);
        cp.ns_kd[i] = (real)unif_ab(0, 40);
        cp.ns_home[i] = cp.q_min[i] + (cp.q_max[i] - cp.q_min[i]) * (real)unif();
      }
    }
    return 1;
  }
  /* an invalid value */
  {
    real bad = coin(0.5) ? (real)NAN : (coin(0.5) ? (real)-1 : (real)INFINITY);
    switch (pick(14)) {
      case 0: cp.kp[pick(MA_NU)] = bad; break;
      case 1: cp.ki[pick(MA_NU)] = bad; break;
      case 2: cp.dt = coin(0.5) ? bad : (real)0; break;
      case 3: cp.tau_max[pick(MA_N)] = coin(0.5) ? bad : (real)0; break;
      case 4: cp.integral_max[pick(MA_NU)] = bad; break;
      case 5: cp.s_e[pick(6)] = 2 + pick(5); break;
      case 6: cp.R_e[pick(9)] = bad; break;
      case 7: cp.damping = coin(0.5) ? bad : (real)0; break;
      case 8: cp.hold_damping = bad; break;
      case 9: cp.f_h_cutoff[pick(MA_NU)] = coin(0.5) ? bad : (real)0.6 / cp.dt; break;
      case 10: /* -1 is a valid bias: NaN, Inf or beyond f_max */
        cp.f_h_bias[pick(MA_NU)] = coin(0.5) ? (real)NAN
                                  : (coin(0.5) ? (real)INFINITY : -cp.f_max * (real)1.5);
        break;
      case 11: /* mass, centre of mass or inertia */
        switch (pick(3)) {
          case 0: cp.payload[0] = coin(0.5) ? bad : (real)0; break;
          case 1: cp.payload[1 + pick(3)] = coin(0.5) ? (real)NAN : (real)20; break;
          default: cp.payload[4 + pick(3)] = coin(0.5) ? bad : (real)1e3; break; /* triangle */
        }
        break;
      case 12: /* a posture gain, or a posture outside the range while the term is on */
        i = pick(MA_N);
        if (coin(0.5)) {
          if (coin(0.5)) cp.ns_kp[i] = bad; else cp.ns_kd[i] = bad;
        } else {
          cp.ns_kd[i] = (real)1;
          cp.ns_home[i] = coin(0.5) ? (real)NAN : cp.q_max[i] + (real)1;
        }
        break;
      default: i = pick(MA_N); cp.q_min[i] = cp.q_max[i] + (real)0.5; break;
    }
  }
  return 0;
}

static void draw_input(void) {
  int i, wild = coin(0.05); /* a state partly beyond the accepted ranges */
  for (i = 0; i < MA_N; ++i) {
    real lo = cp.q_min[i], hi = cp.q_max[i];
    if (hi - lo > (real)100) { lo = (real)-3; hi = (real)3; }
    in.theta[i] = lo + (hi - lo) * (real)(wild ? unif_ab(-0.2, 1.2) : unif());
    in.dtheta[i] = (real)(wild ? 30.0 * normal() : 2.0 * normal());
  }
  if (MA_N >= 6 && coin(0.05)) in.theta[4] = (real)(coin(0.5) ? 0.0 : 1e-6 * normal());
  for (i = 0; i < MA_NU; ++i) {
    in.f_h[i] = (real)(50.0 * normal());
    in.z_d[i] = z0[i] + (real)(0.05 * normal());
    in.u_d[i] = (real)normal();
    in.du_d[i] = (real)(3.0 * normal());
    in.h_d[i] = (real)(20.0 * normal());
  }
}

static void corrupt_input(void) {
  int m, count = 1 + pick(3);
  for (m = 0; m < count; ++m) {
    int f = pick(7), i;
    switch (f) {
      case 0: i = pick(MA_N); in.theta[i] = special(cp.q_max[i]); break;
      case 1: i = pick(MA_N); in.dtheta[i] = special(cp.qd_max[i]); break;
      case 2: in.f_h[pick(MA_NU)] = special(cp.f_max); break;
      case 3: in.z_d[pick(MA_NU)] = special(cp.ref_max); break;
      case 4: in.u_d[pick(MA_NU)] = special(cp.ref_max); break;
      case 5: in.du_d[pick(MA_NU)] = special(cp.ref_max); break;
      default: in.h_d[pick(MA_NU)] = special(cp.ref_max); break;
    }
  }
}

int main(int argc, char **argv) {
  long steps = argc > 1 ? atol(argv[1]) : 100000L, s;
  unsigned long long seed = argc > 2 ? strtoull(argv[2], NULL, 10) : 1ull;
  long n_ok = 0, n_fault[5] = {0, 0, 0, 0, 0}, n_flag[6] = {0, 0, 0, 0, 0, 0};
  long violations = 0, n_invalid = 0, n_perturb = 0;
  int valid = 1, i;
  rng_state ^= seed * 0xD1B54A32D192ED03ull;
  if (rng_state == 0) rng_state = 1;
  t_init(&c, &cp);
  t_nominal_input(&c, &in);
  for (i = 0; i < MA_NU; ++i) z0[i] = in.z_d[i];
  for (s = 0; s < steps; ++s) {
    int rc, faulted;
    if (s == 0 || coin(0.002)) {
      int meant = perturb_params();
      int code = MA(ctrl_commit)(&c, &cp);
      ++n_perturb;
      valid = code == MA_CTRL_OK;
      if (!meant && valid) {
        ++violations;
        fprintf(stderr, "step %ld: an invalid parameter passed validate\n", s);
      }
      n_invalid += !valid;
    }
    if (!valid && coin(0.1)) { /* back to sane parameters */
      t_init(&c, &cp);
      valid = MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK;
    }
    draw_input();
    if (coin(0.4)) corrupt_input();
    if (coin(0.001)) c.integral[pick(MA_NU)] = special((real)1);
    if (coin(0.001)) c.f_h_filtered[pick(MA_NU)] = special((real)1);
    if (coin(0.002)) { /* a tare of a few samples, some corrupted; its codes are checked */
      int k, m = pick(4), rc_t;
      real raw[MA_NU];
      MA(ctrl_tare_begin)(&c, &t_tare);
      for (k = 0; k < m; ++k) {
        int corrupt = coin(0.2);
        for (i = 0; i < MA_NU; ++i) raw[i] = (real)(3.0 * normal());
        if (corrupt) raw[pick(MA_NU)] = special(cp.f_max);
        rc_t = MA(ctrl_tare_add)(&c, raw, coin(0.5) ? NULL : in.f_h);
        if (rc_t != MA_CTRL_OK && rc_t != MA_CTRL_ERR_TARE) ++violations;
      }
      rc_t = MA(ctrl_tare_end)(&c);
      if (rc_t != MA_CTRL_OK && rc_t != MA_CTRL_ERR_TARE && rc_t != MA_CTRL_ERR_BIAS) ++violations;
      if (valid) valid = MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK;
    }
    if (coin(0.002)) { /* a payload identification over random (often meaningless) samples */
      int k, m = pick(5), rc_p;
      real th[MA_N];
      MA(payload_estimate) est;
      MA(ctrl_payload_begin)(&c, &t_payload);
      for (k = 0; k < m; ++k) {
        for (i = 0; i < MA_N; ++i) th[i] = in.theta[i] + (real)(0.3 * normal());
        if (coin(0.2)) th[pick(MA_N)] = special(cp.q_max[0]);
        rc_p = MA(ctrl_payload_add)(&c, th, in.f_h);
        if (rc_p != MA_CTRL_OK && rc_p != MA_CTRL_ERR_IDENT) ++violations;
      }
      rc_p = MA(ctrl_payload_end)(&c, &est);
      if (rc_p != MA_CTRL_OK && rc_p != MA_CTRL_ERR_IDENT && rc_p != MA_CTRL_ERR_PAYLOAD)
        ++violations;
      if (rc_p == MA_CTRL_OK && !MA(ctrl_payload_valid)(cp.payload)) ++violations;
      if (valid) valid = MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK;
    }
    rc = MA(ctrl_step)(&c, &in, &out);
    faulted = c.fault != MA_CTRL_FAULT_NONE;
    for (i = 0; i < MA_N; ++i) {
      int bad = !isfinite(out.tau[i]);
      if (valid && !bad) bad = fabs((double)out.tau[i]) > (double)cp.tau_max[i];
      if (bad) {
        if (violations < 20)
          fprintf(stderr, "step %ld: tau[%d] = %g (tau_max %g, fault %d, status %u)\n", s, i,
                  (double)out.tau[i], (double)cp.tau_max[i], out.fault, out.status);
        ++violations;
      }
    }
    if ((rc == MA_CTRL_OK) == faulted || (rc != MA_CTRL_OK && rc != MA_CTRL_FAULT) ||
        out.fault != c.fault ||
        (faulted != !!(out.status & (MA_CTRL_HOLD | MA_CTRL_ZERO)))) {
      if (violations < 20)
        fprintf(stderr, "step %ld: rc %d fault %d status %u inconsistent\n", s, rc, out.fault,
                out.status);
      ++violations;
    }
    if (rc == MA_CTRL_OK) ++n_ok;
    if (out.fault >= 0 && out.fault < 5) ++n_fault[out.fault];
    for (i = 0; i < 6; ++i) n_flag[i] += (out.status >> i) & 1u;
    if (faulted && coin(0.5)) MA(ctrl_reset)(&c);
  }
  printf("fuzz_step: %ld steps (seed %llu): %ld ok; faulted steps: state %ld, sensor %ld, "
         "reference %ld, numeric %ld\n", steps, seed, n_ok, n_fault[1], n_fault[2], n_fault[3],
         n_fault[4]);
  printf("fuzz_step: flags: saturated %ld, damped %ld, integral clamped %ld, frozen %ld, "
         "hold %ld, zero %ld; %ld parameter sets (%ld invalid)\n", n_flag[0], n_flag[1],
         n_flag[2], n_flag[3], n_flag[4], n_flag[5], n_perturb, n_invalid);
  printf("fuzz_step: %ld violations\n", violations);
  return violations == 0 ? 0 : 1;
}
