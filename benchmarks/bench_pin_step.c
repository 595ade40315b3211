/* bench_pin_step.c: the step functions of the contestant "pin_step" (issue 29, item 1): the
 * law's per-arm part by Pinocchio's C++ API (pin_step.cpp), the object level the generated
 * folder's own.
 *
 * Compiled per twin system <prefix>_pin (a generated folder like any other, its measure,
 * control and control_dls renamed away at its compilation: see the Makefile) with the
 * runtime's configuration macros, like bench_system.c. It defines <prefix>_pin_measure,
 * _control and _control_dls with the generated prototypes, so the runtime's ctrl_step,
 * compiled unchanged, calls them:
 *   measure:     per arm pinstep_arm_measure (p_bi, R_bi, s_bi, f_bi, manipulability, the
 *                arm's terms), then <prefix>_pin_couple (z, R_a, u, h, the object's terms);
 *   control:     <prefix>_pin_couple_control (w_p,i, y_f,i, m_x, n_r), then per arm
 *                pinstep_arm_torque (one rnea at the commanded acceleration);
 *   control_dls: the same with the damped inverse.
 * The step terms hold each arm's PINSTEP_ARM_TERMS, then the object's. Only ctrl_step's path
 * is replaced: the folder's per-arm entry points (board split, the observer's arm<i>_rnea, the
 * friction compensation's velocity) read the model's own layout, so the bench runs this step,
 * like the composed one, with the observer and friction compensation off, on one board.
 * A constructor registers the loader that gives the Pinocchio side its models (the harness
 * calls it before the system's first step).
 */
#include <stddef.h>

#include "bench.h"
#include "multiarm_runtime.h"

typedef MA(real) real;

typedef char pin_step_terms_fit[MA_R * PINSTEP_ARM_TERMS + 15 <= MA_DIM(NTERMS) ? 1 : -1];

static void *g_pin; /* the Pinocchio side's models (pinstep_load) */

int MA(measure)(const real theta[MA_N], const real dtheta[MA_N], const real f_h[MA_NU],
                const real sdot_a[6], const real payload[MA_NPAYLOAD], real z[MA_NU],
                real R_a[9], real u[MA_NU], real h[MA_NU], real w[MA_R],
                real terms[MA_DIM(NTERMS)], MA(step_work) *work) {
  static const int offset[MA_R] = MA_DIM(ARM_OFFSETS);
  real p_b[3 * MA_R], R_b[9 * MA_R], s_b[6 * MA_R], f_b[6 * MA_R], w_arm[MA_R];
  int i;
  for (i = 0; i < MA_R; ++i)
    pinstep_arm_measure(g_pin, i, theta + offset[i], dtheta + offset[i], f_h + 6 * i, p_b + 3 * i,
                        R_b + 9 * i, s_b + 6 * i, f_b + 6 * i, w_arm + i,
                        terms + PINSTEP_ARM_TERMS * i);
  if (w)
    for (i = 0; i < MA_R; ++i) w[i] = w_arm[i];
  return MA(couple)(p_b, R_b, s_b, f_b, sdot_a, payload, z, R_a, u, h,
                    terms + PINSTEP_ARM_TERMS * MA_R, work);
}

static int torques(const real *terms, const real *x_p, const real *x_f, const real *damping,
                   const real *payload, real *tau_pm, real *tau_f, MA(step_work) *work) {
  static const int offset[MA_R] = MA_DIM(ARM_OFFSETS);
  real w_p[MA_NU], y_f[MA_NU], m_x[6], n_r[6];
  int i;
  MA(couple_control)(terms + PINSTEP_ARM_TERMS * MA_R, x_p, x_f, payload, w_p, y_f, m_x, n_r,
                     work);
  for (i = 0; i < MA_R; ++i)
    pinstep_arm_torque(g_pin, i, terms + PINSTEP_ARM_TERMS * i, w_p + 6 * i, y_f + 6 * i, m_x,
                       n_r, damping, tau_pm + offset[i], tau_f + offset[i]);
  return 0;
}

int MA(control)(const real terms[MA_DIM(NTERMS)], const real sigma[MA_N], const real x_p[MA_NU],
                const real x_f[MA_NU], const real payload[MA_NPAYLOAD], real tau_pm[MA_N],
                real tau_f[MA_N], MA(step_work) *work) {
  (void)sigma; /* six-joint arms: no null space */
  return torques(terms, x_p, x_f, NULL, payload, tau_pm, tau_f, work);
}

int MA(control_dls)(const real terms[MA_DIM(NTERMS)], const real sigma[MA_N],
                    const real x_p[MA_NU], const real x_f[MA_NU], const real damping[1],
                    const real payload[MA_NPAYLOAD], real tau_pm[MA_N], real tau_f[MA_N],
                    MA(step_work) *work) {
  (void)sigma;
  return torques(terms, x_p, x_f, damping, payload, tau_pm, tau_f, work);
}

static int load(const char *path, char *err, int errlen) {
  g_pin = pinstep_load(path, err, errlen);
  if (g_pin && pinstep_r(g_pin) != MA_R) {
    g_pin = NULL;
    if (errlen > 0) err[0] = '\0';
    return 0;
  }
  return g_pin != NULL;
}

#define STR_(x) #x
#define STR(x) STR_(x)

static const bench_pin_step desc = {STR(MULTIARM_PREFIX), load};

__attribute__((constructor)) static void register_pin_step(void) { bench_register_pin_step(&desc); }
