/* rt_loop.c: the control step in a 7 ms real-time loop against a trivial plant.
 *
 *   rt_loop [CYCLES (default 1000)] [--no-fifo]
 *
 * Every period (the controller's dt, 7 ms) the loop sleeps with clock_nanosleep until an
 * absolute CLOCK_MONOTONIC deadline (deadline k = start + k dt, so errors do not accumulate),
 * reads the plant, calls <prefix>_ctrl_step and integrates the plant one period. It asks for
 * SCHED_FIFO (and mlockall) and falls back silently to the default policy when that is not
 * permitted; the output says which it got.
 *
 * Plant: the arms' own joint inertia with the bias exactly cancelled, theta_ddot =
 * D(theta)^-1 (tau - L) (D from the generated arm_terms, L from the generated L: the model
 * compensation of the law), integrated by semi-implicit Euler;
 * no contact, so the law runs with S_e = S_i = I (everything position controlled: tau_f is
 * still computed, and is zero; the unused force integral runs into its clamp, so the final
 * status shows INTEGRAL_CLAMPED) and the object centre tracks a 2 cm circle at 0.5 Hz.
 * --no-fifo skips the SCHED_FIFO request (to compare).
 *
 * Prints the execution time of ctrl_step alone (median, p99, max) and the period jitter
 * |actual period - dt| and wake-up latency (actual wake - deadline): median, p99, max.
 * Unlike the runtime, this example uses stdio and the heap (for its statistics). */
#define _POSIX_C_SOURCE 200809L
#include "multiarm_runtime.h"

#include <errno.h>
#include <math.h>
#include <sched.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <time.h>

typedef MA(real) real;
#define STR_(x) #x
#define STR(x) STR_(x)

static MA(controller) ctrl;
static MA(ctrl_scratch) scratch;
static MA(ctrl_params) params;
static MA(ctrl_input) in;
static MA(ctrl_output) out;
static MA(work) plant_work;            /* the plant's model: arm_terms, L */
static MA(step_work) plant_step_work;  /* and its z */

static long long ns_of(const struct timespec *t) {
  return (long long)t->tv_sec * 1000000000LL + (long long)t->tv_nsec;
}

static void add_ns(struct timespec *t, long long ns) {
  long long v = ns_of(t) + ns;
  t->tv_sec = (time_t)(v / 1000000000LL);
  t->tv_nsec = (long)(v % 1000000000LL);
}

static int cmp_ll(const void *a, const void *b) {
  long long x = *(const long long *)a, y = *(const long long *)b;
  return (x > y) - (x < y);
}

/* median, p99, max of n values (sorted in place), in microseconds */
static void stats(long long *v, long n, double *med, double *p99, double *mx) {
  long i99;
  if (n <= 0) { *med = *p99 = *mx = 0.0; return; }
  qsort(v, (size_t)n, sizeof *v, cmp_ll);
  i99 = (long)ceil(0.99 * (double)n) - 1;
  if (i99 < 0) i99 = 0;
  *med = (n % 2 ? (double)v[n / 2] : 0.5 * ((double)v[n / 2 - 1] + (double)v[n / 2])) / 1e3;
  *p99 = (double)v[i99] / 1e3;
  *mx = (double)v[n - 1] / 1e3;
}

/* Solve A x = b (n x n, column-major, overwritten) by Gaussian elimination with pivoting. */
static int solve(double *A, double *b, int n) {
  int i, j, k;
  for (k = 0; k < n; ++k) {
    int p = k;
    for (i = k + 1; i < n; ++i) if (fabs(A[i + n * k]) > fabs(A[p + n * k])) p = i;
    if (A[p + n * k] == 0.0) return -1;
    if (p != k) {
      for (j = 0; j < n; ++j) { double t = A[k + n * j]; A[k + n * j] = A[p + n * j]; A[p + n * j] = t; }
      { double t = b[k]; b[k] = b[p]; b[p] = t; }
    }
    for (i = k + 1; i < n; ++i) {
      double f = A[i + n * k] / A[k + n * k];
      for (j = k; j < n; ++j) A[i + n * j] -= f * A[k + n * j];
      b[i] -= f * b[k];
    }
  }
  for (k = n - 1; k >= 0; --k) {
    for (j = k + 1; j < n; ++j) b[k] -= A[k + n * j] * b[j];
    b[k] /= A[k + n * k];
  }
  return 0;
}

int main(int argc, char **argv) {
  long cycles = argc > 1 ? atol(argv[1]) : 1000L, k, n_lat = 0, n_per = 0, faults = 0;
  long late = 0;
  long long period_ns, *exec_ns, *lat_ns, *per_ns, prev_wake = 0;
  struct timespec deadline, wake, t0, t1;
  struct sched_param sp;
  char policy[160];
  real z0[MA_NU], Dm[MA_N * MA_N], Lm[MA_N], theta[MA_N], dtheta[MA_N];
  double A[MA_N * MA_N], acc[MA_N], max_pos_err = 0.0, med, p99, mx;
  const double amp = 0.02, omega = 2.0 * 3.14159265358979 * 0.5;
  int i, locked = 0;

  if (cycles < 1) cycles = 1;
  exec_ns = (long long *)malloc(sizeof(long long) * (size_t)cycles);
  lat_ns = (long long *)malloc(sizeof(long long) * (size_t)cycles);
  per_ns = (long long *)malloc(sizeof(long long) * (size_t)cycles);
  if (!exec_ns || !lat_ns || !per_ns) return 2;

  MA(ctrl_init)(&ctrl, &scratch);
  MA(ctrl_params_get)(&ctrl, &params);
  for (i = 0; i < 6; ++i) params.s_e[i] = 1;
  for (i = 0; i < MA_NU - 6; ++i) params.s_i[i] = 1;
  if (MA(ctrl_commit)(&ctrl, &params) != MA_CTRL_OK) return 2;
  period_ns = (long long)((double)params.dt * 1e9 + 0.5);
  for (i = 0; i < MA_N; ++i) {
    real lo = params.q_min[i], hi = params.q_max[i];
    theta[i] = (hi - lo < (real)100) ? lo + (real)0.4 * (hi - lo) : (real)0.3;
    dtheta[i] = (real)0;
  }
  MA(z)(theta, z0, NULL, NULL, &plant_step_work);

  memset(&sp, 0, sizeof sp);
  sp.sched_priority = sched_get_priority_max(SCHED_FIFO) > 80 ? 80 : sched_get_priority_max(SCHED_FIFO);
  if (argc > 2 && strcmp(argv[2], "--no-fifo") == 0) {
    sprintf(policy, "SCHED_OTHER (--no-fifo)");
  } else if (sched_setscheduler(0, SCHED_FIFO, &sp) == 0) {
    locked = mlockall(MCL_CURRENT | MCL_FUTURE) == 0;
    sprintf(policy, "SCHED_FIFO priority %d%s", sp.sched_priority,
            locked ? ", memory locked" : ", mlockall failed");
  } else {
    sprintf(policy, "SCHED_OTHER (SCHED_FIFO not permitted: %s)", strerror(errno));
  }

  clock_gettime(CLOCK_MONOTONIC, &deadline);
  for (k = 0; k < cycles; ++k) {
    double t = (double)(k + 1) * (double)params.dt, s = sin(omega * t), co = cos(omega * t);
    int rc;
    add_ns(&deadline, period_ns);
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &deadline, NULL) == EINTR) {}
    clock_gettime(CLOCK_MONOTONIC, &wake);
    lat_ns[n_lat] = ns_of(&wake) - ns_of(&deadline);
    late += lat_ns[n_lat++] > period_ns;
    if (k > 0) per_ns[n_per++] = llabs(ns_of(&wake) - prev_wake - period_ns);
    prev_wake = ns_of(&wake);

    /* read the plant, set the references */
    for (i = 0; i < MA_N; ++i) { in.theta[i] = theta[i]; in.dtheta[i] = dtheta[i]; }
    for (i = 0; i < MA_NU; ++i) {
      in.f_h[i] = in.h_d[i] = in.u_d[i] = in.du_d[i] = (real)0;
      in.z_d[i] = z0[i];
    }
    in.z_d[0] = z0[0] + (real)(amp * s);
    in.z_d[1] = z0[1] + (real)(amp * (co - 1.0));
    in.u_d[0] = (real)(amp * omega * co);
    in.u_d[1] = (real)(-amp * omega * s);
    in.du_d[0] = (real)(-amp * omega * omega * s);
    in.du_d[1] = (real)(-amp * omega * omega * co);

    clock_gettime(CLOCK_MONOTONIC, &t0);
    rc = MA(ctrl_step)(&ctrl, &in, &out);
    clock_gettime(CLOCK_MONOTONIC, &t1);
    exec_ns[k] = ns_of(&t1) - ns_of(&t0);
    faults += rc != MA_CTRL_OK;
    for (i = 0; i < 3; ++i) {
      double e = fabs((double)(in.z_d[i] - out.z_c[i]));
      if (k > cycles / 2 && e > max_pos_err) max_pos_err = e;
    }

    /* the plant: theta_ddot = D^-1 (tau - L), semi-implicit Euler over one period */
    MA(arm_terms)(theta, dtheta, NULL, NULL, NULL, Dm, NULL, &plant_work);
    MA(L)(theta, dtheta, NULL, params.payload, Lm, &plant_work);
    for (i = 0; i < MA_N * MA_N; ++i) A[i] = (double)Dm[i];
    for (i = 0; i < MA_N; ++i) acc[i] = (double)(out.tau[i] - Lm[i]);
    if (rc != MA_CTRL_OK || solve(A, acc, MA_N) != 0)
      for (i = 0; i < MA_N; ++i) acc[i] = 0.0;
    for (i = 0; i < MA_N; ++i) {
      dtheta[i] = (real)((double)dtheta[i] + (double)params.dt * acc[i]);
      theta[i] = (real)((double)theta[i] + (double)params.dt * (double)dtheta[i]);
    }
  }

  printf("rt_loop: %s_ctrl_step, r = %d, n = %d, %s, period %.3f ms, %ld cycles, %s\n",
         STR(MULTIARM_PREFIX), MA_R, MA_N,
         MA_DIM(SINGLE_PRECISION) ? "float" : "double", (double)period_ns / 1e6, cycles, policy);
  stats(exec_ns, cycles, &med, &p99, &mx);
  printf("rt_loop: step execution time   median %8.2f us  p99 %8.2f us  max %8.2f us\n", med, p99,
         mx);
  stats(per_ns, n_per, &med, &p99, &mx);
  printf("rt_loop: period jitter |T-dt|  median %8.2f us  p99 %8.2f us  max %8.2f us\n", med, p99,
         mx);
  stats(lat_ns, n_lat, &med, &p99, &mx);
  printf("rt_loop: wake-up latency       median %8.2f us  p99 %8.2f us  max %8.2f us\n", med, p99,
         mx);
  printf("rt_loop: %ld of %ld wake-ups later than one period\n", late, cycles);
  printf("rt_loop: %ld faulted steps, final fault %d, status %u; object position tracking error "
         "(second half) max %.3g m\n", faults, out.fault, out.status, max_pos_err);
  free(exec_ns);
  free(lat_ns);
  free(per_ns);
  return faults == 0 ? 0 : 1;
}
