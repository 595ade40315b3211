/* test_work.c: the controller's scratch (the caller's MA(ctrl_scratch)) is sized for the functions the runtime calls, and they
 * never reach beyond it (issue 29 item 4).
 *  - the generated <PREFIX>_SZ_*_STEP (the maxima over the functions that take
 *    <prefix>_step_work) are at most the model's <PREFIX>_SZ_* and the real work is smaller;
 *    the scratch's work member is a <prefix>_step_work and its last member;
 *  - every function that takes <prefix>_step_work, called on a work allocated alone on the
 *    heap, and every path of the runtime that calls them (ctrl_step exact and damped, with the
 *    friction compensation, the observer and a friction identification, the safe output, the
 *    payload identification), on a scratch allocated alone; w is the work's last array and
 *    the work the scratch's last member, so an access past the smaller work leaves the
 *    allocation (under ASan the bytes of tail padding after w, 4 in float, are poisoned too):
 *    under ASan (runtime_checks' asan build, -DMULTIARM_SANITIZE=ON) a heap-buffer-overflow,
 *    which fails this test (a work one real short is caught in measure, the largest); the
 *    split step of every arm too (each board's scratch alone on the heap: its kernels are the ones the
 *    function test calls on the exact work). Without ASan it checks the sizes and that every
 *    call returns. */
#include "test_util.h"

#include <stddef.h>
#include <stdlib.h>

#if defined(__SANITIZE_ADDRESS__)
#define T_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define T_ASAN 1
#endif
#endif
#ifdef T_ASAN
#include <sanitizer/asan_interface.h>
#endif

/* The bytes from a work's start to the end of w, its last array, and the same for a
 * scratch, whose last member is its work. */
#define STEP_WORK_EXTENT (offsetof(MA(step_work), w) + sizeof(((MA(step_work) *)0)->w))
#define SCRATCH_EXTENT (offsetof(MA(ctrl_scratch), work) + STEP_WORK_EXTENT)

/* size bytes on the heap, of which those from used on (tail padding) are poisoned under ASan. */
static void *alloc_poisoned(size_t size, size_t used) {
  unsigned char *p = (unsigned char *)malloc(size);
#ifdef T_ASAN
  if (p && used < size) ASAN_POISON_MEMORY_REGION(p + used, size - used);
#else
  (void)used;
#endif
  return p;
}

static void free_poisoned(void *p, size_t size) {
#ifdef T_ASAN
  if (p) ASAN_UNPOISON_MEMORY_REGION(p, size);
#else
  (void)size;
#endif
  free(p);
}

static void test_sizes(void) {
  printf("work: arg %d res %d iw %d w %d; step work: arg %d res %d iw %d w %d; "
         "sizeof %zu against %zu B\n", MA_DIM(SZ_ARG), MA_DIM(SZ_RES), MA_DIM(SZ_IW),
         MA_DIM(SZ_W), MA_DIM(SZ_ARG_STEP), MA_DIM(SZ_RES_STEP), MA_DIM(SZ_IW_STEP),
         MA_DIM(SZ_W_STEP), sizeof(MA(step_work)), sizeof(MA(work)));
  CHECK(MA_DIM(SZ_ARG_STEP) <= MA_DIM(SZ_ARG) && MA_DIM(SZ_RES_STEP) <= MA_DIM(SZ_RES) &&
            MA_DIM(SZ_IW_STEP) <= MA_DIM(SZ_IW),
        "the step's arg / res / iw within the model's");
  CHECK(MA_DIM(SZ_W_STEP) < MA_DIM(SZ_W), "the step's work %d below the model's %d",
        MA_DIM(SZ_W_STEP), MA_DIM(SZ_W));
  CHECK(sizeof(MA(step_work)) < sizeof(MA(work)), "the step's scratch is the smaller");
  CHECK(sizeof(((MA(ctrl_scratch) *)0)->work) == sizeof(MA(step_work)),
        "the scratch holds a step work");
  CHECK(offsetof(MA(ctrl_scratch), work) + sizeof(MA(step_work)) == sizeof(MA(ctrl_scratch)),
        "the work is the scratch's last member");
  CHECK(STEP_WORK_EXTENT <= sizeof(MA(step_work)) &&
            sizeof(MA(step_work)) - STEP_WORK_EXTENT < sizeof(void *),
        "w is the work's last member");
}

/* Every function that takes the step work, on a work of exactly its size, alone on the heap,
 * at a nominal state (measure's step terms feed control, the couple's object terms feed
 * couple_control, each arm's terms its torque and rnea). */
static void test_functions(const ctrl_input *in, const real *payload) {
  static const MA(arm_measure_fn) arm_measure[MA_R] = MA_DIM(ARM_MEASURES);
  static const MA(arm_torque_fn) arm_torque[MA_R] = MA_DIM(ARM_TORQUES);
  static const MA(arm_torque_dls_fn) arm_torque_dls[MA_R] = MA_DIM(ARM_TORQUES_DLS);
  static const MA(arm_rnea_fn) arm_rnea[MA_R] = MA_DIM(ARM_RNEAS);
  static const int offset[MA_R] = MA_DIM(ARM_OFFSETS);
  static const int nterms[MA_R] = MA_DIM(ARM_NTERMS);
  static real terms[MA_DIM(NTERMS)], arm_terms[MA_DIM(NTERMS_ARM_MAX)], obj[MA_DIM(NOBJECT)];
  static const real zeros[MA_NU > MA_N ? MA_NU : MA_N];
  real z[MA_NU], R_a[9], p_a[3], u[MA_NU], h[MA_NU], f_a[6], w[MA_R], tau_pm[MA_N], tau_f[MA_N];
  real p_b[3 * MA_R], R_b[9 * MA_R], s_b[6 * MA_R], f_b[6 * MA_R], w_p[MA_NU], y_f[MA_NU];
  real m_x[6], n_r[6], tau[MA_DIM(N_ARM_MAX)], v[MA_N];
  const real damping = (real)0.05;
  MA(step_work) *work =
      (MA(step_work) *)alloc_poisoned(sizeof(MA(step_work)), STEP_WORK_EXTENT);
  int k, ok = 1, t = 0;
  if (!work) { CHECK(0, "malloc"); return; }
  ok &= MA(z)(in->theta, z, R_a, p_a, work) == 0;
  ok &= MA(sensor)(in->theta, in->dtheta, in->f_h, in->du_d, payload, h, f_a, work) == 0;
  ok &= MA(measure)(in->theta, in->dtheta, in->f_h, in->du_d, payload, z, R_a, u, h, w, terms,
                    work) == 0;
  ok &= MA(control)(terms, zeros, in->du_d, in->h_d, payload, tau_pm, tau_f, work) == 0;
  ok &= MA(control_dls)(terms, zeros, in->du_d, in->h_d, &damping, payload, tau_pm, tau_f,
                        work) == 0;
  ok &= MA(velocity)(terms, in->u_d, v, work) == 0;
  ok &= MA(velocity_dls)(terms, in->u_d, &damping, v, work) == 0;
  for (k = 0; k < MA_R; ++k) {
    const real *q = in->theta + offset[k], *qd = in->dtheta + offset[k], *f = in->f_h + 6 * k;
    ok &= arm_measure[k](q, qd, f, p_b + 3 * k, R_b + 9 * k, s_b + 6 * k, f_b + 6 * k, w + k,
                         arm_terms, work) == 0;
  }
  ok &= MA(couple)(p_b, R_b, s_b, f_b, in->du_d, payload, z, R_a, u, h, obj, work) == 0;
  ok &= MA(couple_control)(obj, in->du_d, in->h_d, payload, w_p, y_f, m_x, n_r, work) == 0;
  for (k = 0; k < MA_R; t += nterms[k], ++k) {
    const real *q = in->theta + offset[k], *qd = in->dtheta + offset[k], *f = in->f_h + 6 * k;
    ok &= arm_measure[k](q, qd, f, p_b + 3 * k, R_b + 9 * k, s_b + 6 * k, f_b + 6 * k, w + k,
                         arm_terms, work) == 0;
    ok &= arm_torque[k](arm_terms, zeros, w_p + 6 * k, y_f + 6 * k, m_x, n_r, tau, tau, work) == 0;
    ok &= arm_torque_dls[k](arm_terms, zeros, w_p + 6 * k, y_f + 6 * k, m_x, n_r, &damping, tau,
                            tau, work) == 0;
    ok &= arm_rnea[k](terms + t, zeros, f, tau, work) == 0;
  }
  CHECK(ok, "every step-work function returns 0");
  CHECK(t_all_finite(tau_pm, MA_N) && t_all_finite(obj, MA_DIM(NOBJECT)), "finite results");
  free_poisoned(work, sizeof *work);
}

/* The runtime's paths, on a controller and its scratch alone on the heap, up to the end of its
 * work's w. */
static void test_runtime_paths(const ctrl_input *nominal) {
  controller *c = (controller *)malloc(sizeof(controller));
  MA(ctrl_scratch) *s =
      (MA(ctrl_scratch) *)alloc_poisoned(sizeof(MA(ctrl_scratch)), SCRATCH_EXTENT);
  ctrl_params p;
  ctrl_input in = *nominal;
  ctrl_output out;
  MA(payload_estimate) est;
  MA(friction_estimate) fest;
  int i, k, ok = 1;
  if (!c || !s) { CHECK(0, "malloc"); free(c); free_poisoned(s, sizeof *s); return; }
  MA(ctrl_init)(c, s);
  MA(ctrl_defaults)(&p);
  for (i = 0; i < MA_N; ++i) {
    p.fr_viscous[i] = (real)0.2;
    p.fr_coulomb_pos[i] = (real)0.5;
    p.fr_coulomb_neg[i] = (real)-0.5;
    p.dob_max[i] = (real)5;
  }
  p.dob_cutoff = (real)10;
  CHECK(MA(ctrl_commit)(c, &p) == MA_CTRL_OK, "friction and observer on commit");
  for (i = 0; i < MA_NU; ++i) in.u_d[i] = (real)0.02 * (real)((i % 3) - 1);
  CHECK(MA(ctrl_friction_begin)(c, &t_friction, (real)0) == MA_CTRL_OK,
        "a friction identification runs");
  for (k = 0; k < 6; ++k) { /* exact inverse: measure, control, velocity, rnea */
    for (i = 0; i < MA_N; ++i) in.dtheta[i] = nominal->dtheta[i] + (real)0.01 * (real)k;
    ok &= MA(ctrl_step)(c, &in, &out) == MA_CTRL_OK;
  }
  (void)MA(ctrl_friction_end)(c, &fest);
  MA(ctrl_params_get)(c, &p);
  p.manipulability_min = (real)1e9; /* damped: control_dls, velocity_dls */
  CHECK(MA(ctrl_commit)(c, &p) == MA_CTRL_OK, "damped commit");
  for (k = 0; k < 3; ++k) ok &= MA(ctrl_step)(c, &in, &out) == MA_CTRL_OK;
  CHECK(ok && (out.status & MA_CTRL_DAMPED) && !t_all_zero(out.tau_fr, MA_N),
        "exact and damped steps with friction and observer (status %u)", out.status);
  in.f_h[0] = (real)NAN; /* the safe output: measure, control_dls */
  CHECK(MA(ctrl_step)(c, &in, &out) == MA_CTRL_FAULT && (out.status & MA_CTRL_HOLD), "hold");
  CHECK(MA(ctrl_payload_begin)(c, &t_payload) == MA_CTRL_OK, "payload identification");
  for (k = 0; k < 3; ++k) {
    for (i = 0; i < MA_N; ++i) in.theta[i] = nominal->theta[i] + (real)0.05 * (real)(k * (i % 2));
    CHECK(MA(ctrl_payload_add)(c, in.theta, nominal->f_h) == MA_CTRL_OK, "payload sample %d", k);
  }
  (void)MA(ctrl_payload_end)(c, &est); /* sensor, z */
  free(c);
  free_poisoned(s, sizeof *s);
}

/* Arm k's board input from the nominal state (the references on every board). */
static void board_input_of(const ctrl_input *nominal, int k, MA(board_input) *bin) {
  static const int offset[MA_R] = MA_DIM(ARM_OFFSETS);
  static const int joints[MA_R] = MA_DIM(ARM_JOINTS);
  int i;
  memset(bin, 0, sizeof *bin);
  for (i = 0; i < joints[k]; ++i) {
    bin->theta[i] = nominal->theta[offset[k] + i];
    bin->dtheta[i] = nominal->dtheta[offset[k] + i];
  }
  for (i = 0; i < 6; ++i) bin->f_h[i] = nominal->f_h[6 * k + i];
  memcpy(bin->z_d, nominal->z_d, sizeof bin->z_d);
}

/* The split step: one board per arm, each and its scratch alone on the heap (arm<i>_measure,
 * couple, couple_control, arm<i>_torque and _torque_dls, arm<i>_rnea). */
static void test_boards(const ctrl_input *nominal) {
  MA(board) *b[MA_R];
  MA(ctrl_scratch) *s[MA_R];
  ctrl_params p;
  MA(msg_up) msgs[MA_R];
  const MA(msg_up) *sent[MA_R];
  MA(board_input) bin;
  MA(board_output) bout;
  int k, step, ok = 1;
  for (k = 0; k < MA_R; ++k) {
    b[k] = (MA(board) *)malloc(sizeof *b[k]);
    s[k] = (MA(ctrl_scratch) *)alloc_poisoned(sizeof(MA(ctrl_scratch)), SCRATCH_EXTENT);
    if (!b[k] || !s[k]) { CHECK(0, "malloc"); return; }
    MA(board_init)(b[k], k, s[k]);
    MA(ctrl_defaults)(&p);
    p.dob_cutoff = (real)10;
    CHECK(MA(ctrl_commit)(&b[k]->c, &p) == MA_CTRL_OK, "board %d commits", k);
  }
  for (step = 0; step < 6; ++step) {
    for (k = 0; k < MA_R; ++k) {
      if (step == 3) { /* damped from step 3 */
        p.manipulability_min = (real)1e9;
        CHECK(MA(ctrl_commit)(&b[k]->c, &p) == MA_CTRL_OK, "board %d damped commit", k);
      }
      board_input_of(nominal, k, &bin);
      ok &= MA(board_step_measure)(b[k], &bin, &msgs[k]) == MA_CTRL_OK;
      sent[k] = &msgs[k];
    }
    for (k = 0; k < MA_R; ++k) {
      board_input_of(nominal, k, &bin);
      ok &= MA(board_step_torque)(b[k], &bin, sent, &bout) == MA_CTRL_OK;
    }
  }
  CHECK(ok && (bout.status & MA_CTRL_DAMPED), "six split steps on every board, exact then damped");
  for (k = 0; k < MA_R; ++k) {
    free(b[k]);
    free_poisoned(s[k], sizeof *s[k]);
  }
}

int main(void) {
  static controller c0;
  static ctrl_params c0p;
  ctrl_input in;
  t_init(&c0, &c0p);
  t_nominal_input(&c0, &in);
  test_sizes();
  test_functions(&in, c0p.payload);
  test_runtime_paths(&in);
  test_boards(&in);
  return t_report("test_work");
}
