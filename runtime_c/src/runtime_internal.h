/* runtime_internal.h: the runtime's private header, shared by its source files (the .c files
 * beside it) and by nothing else; the API is include/multiarm_runtime.h.
 *
 * It holds what more than one of the files needs: the scalar type and its literal / libm
 * macros, the model's default limits, the small checks (static inline), and the functions and
 * tables one file defines for another. Those are external symbols, so each carries the model
 * prefix through MA(rt_...) (<prefix>_rt_...): the runtimes of two models still link into one
 * binary. None of them is API: they may change with any release.
 *
 *   runtime_math.c        rotations (exp / log on SO(3), the rotation error), the selection
 *   runtime_params.c      ctrl_init / ctrl_validate / ctrl_reset, ctrl_payload_valid, the tables
 *   runtime_estimation.c  tare, payload identification
 *   runtime_observer.c    the disturbance observer, the null-space posture term's sigma
 *   runtime_friction.c    friction compensation at J^+ u_d, friction identification, the
 *                         joint torque loop
 *   runtime_law.c         the wrist filter, the law (7), saturation, the safe output, ctrl_step
 *   runtime_board.c       the split step, one board per arm (board_*)
 */
#ifndef MULTIARM_RUNTIME_INTERNAL_H
#define MULTIARM_RUNTIME_INTERNAL_H

#include "multiarm_runtime.h"

#include <float.h>
#include <math.h>
#include <stddef.h>

typedef MA(real) real;
#define C_(x) MA_DIM(C)(x)
#define M_(fn) MA_DIM(MATH)(fn)

/* ---- the model's defaults (runtime_params.c) ------------------------------------------------- */

extern const real MA(rt_q_lower)[MA_N];
extern const real MA(rt_q_upper)[MA_N];
extern const real MA(rt_tau_limit)[MA_N];
extern const real MA(rt_qd_limit)[MA_N];
extern const real MA(rt_payload_default)[MA_NPAYLOAD];
#define LIMIT_NONE C_(1e9)
#define TAU_MAX_FALLBACK C_(500.0)
#define QD_MAX_FALLBACK C_(20.0)
#define DEFAULT_DAMPING C_(0.05)
#define DEFAULT_HOLD_DAMPING C_(5.0)
#define TWO_PI C_(6.283185307179586)

/* The model's own torque and speed limits of joint i (the defaults of tau_max and qd_max, and
 * what the safe output holds to when the parameters are not trusted). */
static inline real default_tau_max(int i) {
  return MA(rt_tau_limit)[i] < LIMIT_NONE ? MA(rt_tau_limit)[i] : TAU_MAX_FALLBACK;
}

static inline real default_qd_max(int i) {
  return MA(rt_qd_limit)[i] < LIMIT_NONE ? MA(rt_qd_limit)[i] : QD_MAX_FALLBACK;
}

/* The safe output's bound on joint i's torque: MA_HOLD_TORQUE_FRACTION of the smaller of the
 * controller's tau_max and the model's own limit (only the model's when the parameters are not
 * trusted): a tau_max raised past the actuator never raises the hold (ctrl_step and the board
 * step hold alike). */
static inline real hold_limit(const MA(controller) *c, int i, int trusted) {
  const real model = default_tau_max(i);
  const real own = trusted && c->active.tau_max[i] < model ? c->active.tau_max[i] : model;
  return C_(MA_HOLD_TORQUE_FRACTION) * own;
}

/* ---- small helpers --------------------------------------------------------------------------- */

/* Every |x_i| <= bound, bound finite (every caller's is a validated f_max or ref_max: the
 * committed copy only ever holds validated values or the defaults), so a NaN or an infinity
 * fails the comparison by itself (no isfinite per element: 60 elements a step). */
static inline int all_finite(const real *x, int n, real bound) {
  int i;
  for (i = 0; i < n; ++i) {
    if (!(M_(fabs)(x[i]) <= bound)) return 0;
  }
  return 1;
}

static inline int finite_nonneg(const real *x, int n) {
  int i;
  for (i = 0; i < n; ++i) {
    if (!isfinite(x[i]) || x[i] < C_(0.0)) return 0;
  }
  return 1;
}

static inline int finite_positive(const real *x, int n) {
  int i;
  for (i = 0; i < n; ++i) {
    if (!isfinite(x[i]) || x[i] <= C_(0.0)) return 0;
  }
  return 1;
}

static inline void clear(real *x, int n) {
  int i;
  for (i = 0; i < n; ++i) x[i] = C_(0.0);
}

/* ---- rotations, the selection, symmetric eigen-decomposition (runtime_math.c) ---------------- */

void MA(rt_rotation_error)(const real *phi_d, const real *phi_c, const real *R_c, real *e);
void MA(rt_select3)(const real *R, const int *s, const real *x, real *y);
void MA(rt_sym_eig)(real *a, real *v, real *lam, int n);

/* ---- the law's pieces (runtime_law.c), shared with the board split --------------------------- */

int MA(rt_filter_wrench)(const MA(controller) *c, int first, int count, const real *f_raw,
                         real *y);
int MA(rt_saturate_torque)(const real *tau_max, int n, const real *tau_pm, const real *tau_f,
                           const real *tau_fr, const real *tau_d, real *tau, int *saturated);
int MA(rt_state_usable)(const MA(controller) *c, int first, int count, const real *theta,
                        const real *dtheta, int trusted);
void MA(rt_object_law)(MA(controller) *c, const real *z_d, const real *u_d, const real *du_d,
                       const real *h_d, const real *z_c, const real *u_c, const real *h_c,
                       const real *R_a, int saturated_last, real *integral_new,
                       real *z_integral_new, real *x_p, real *x_f);

/* ---- the observer and the null-space term (runtime_observer.c) ------------------------------- */

/* The row of the observer's histories (dob_tau_sent, dob_fr_sent, jts_sent) that holds the
 * step `age` steps before the last committed one (age 0: the last), a ring indexed by a mask. */
typedef char MA(rt_history_is_a_power_of_two)[(MA_DOB_HISTORY & (MA_DOB_HISTORY - 1)) ? -1 : 1];
static inline int MA(rt_sent_row)(const MA(controller) *c, int age) {
  return (c->dob_head + age) & (MA_DOB_HISTORY - 1);
}
int MA(rt_observe_arm)(MA(controller) *c, int k, const real *terms, const real *dtheta,
                       real *dob_new, real *raw);
void MA(rt_commit_observer_joints)(MA(controller) *c, int o, int n, const real *tau,
                                   const real *tau_fr, const real *tau_jts, const real *dob_new,
                                   const real *dtheta);
void MA(rt_posture_sigma)(const MA(controller) *c, int first, int count, const real *theta,
                          const real *dtheta, real *sigma);

/* ---- friction (runtime_friction.c) ---------------------------------------------------------- */

/* Whether the committed friction compensation is on: a flag ctrl_commit and
 * ctrl_friction_end set from rt_friction_nonzero (the step does not scan 3 N coefficients). */
static inline int MA(rt_friction_on)(const MA(controller) *c) { return c->friction_on; }
int MA(rt_friction_nonzero)(const MA(ctrl_params) *p);
int MA(rt_friction_valid)(const MA(ctrl_params) *p);
int MA(rt_friction_compensation)(MA(controller) *c, const real *u_d, int damped, real *v,
                                 real *tau_fr);
/* The friction identification's regressor (see the header, "Friction identification"): on a
 * system with a redundant arm, v (J^+ u_d) += dtheta - J^+ u_c, the measured self-motion J^+ u_d
 * leaves out (the damped inverse on a damped step); otherwise v is left as it is. Returns 0
 * when a value is not finite. */
int MA(rt_friction_self_motion)(MA(controller) *c, const real *dtheta, const real *u_c,
                                int damped, real *v);
/* The joint torque loop (runtime_friction.c): on when jts_gain > 0; its new estimate and
 * compensation from the link-side torques tau_s (0 when a value is not finite). */
int MA(rt_jts_on)(const MA(controller) *c);
int MA(rt_jts_loop)(const MA(controller) *c, const real *tau_s, const real *dtheta,
                    real *estimate_new, real *tau_jts);

#endif /* MULTIARM_RUNTIME_INTERNAL_H */
