/* embedded_step.c: the runtime as firmware uses it: static storage only (no heap, no stdio),
 * init + commit once, then one ctrl_step per period. Here the "sensor reads" are left at the
 * zero-initialised inputs (a usable state for arms whose joint ranges contain 0: otherwise the
 * step returns the zero-torque safe output) and it runs a fixed number of steps, so that it
 * also runs on a host. .ci/runtime_checks.sh links it for Cortex-M4F / M7 to report sizes. */
#include "multiarm_runtime.h"

static MA(controller) ctrl;     /* what lasts between steps */
static MA(ctrl_scratch) scratch; /* what one step works in (could be the task's stack) */
static MA(ctrl_params) params;  /* the caller's parameters: needed only to commit */
static MA(ctrl_input) in;
static MA(ctrl_output) out;
volatile MA(real) torque_sink; /* stands for the torque command register */

int main(void) {
  int k, i;
  MA(ctrl_defaults)(&params);
  if (MA(ctrl_init)(&ctrl, &scratch) != MA_CTRL_OK || MA(ctrl_commit)(&ctrl, &params) != MA_CTRL_OK)
    return 1;
  for (k = 0; k < 100; ++k) {
    /* read theta, dtheta, f_h; compute the references z_d, u_d, du_d, h_d ... */
    (void)MA(ctrl_step)(&ctrl, &in, &out);
    for (i = 0; i < MA_N; ++i) torque_sink = out.tau[i];
  }
  return 0;
}
