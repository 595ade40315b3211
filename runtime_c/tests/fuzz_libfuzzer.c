/* fuzz_libfuzzer.c: libFuzzer target of ctrl_step (built with clang only; not a ctest).
 * The fuzzer's bytes fill the inputs (theta, dtheta, f_h, z_d, u_d, du_d, h_d) and, when
 * there are more, a few parameters (validated; the step runs either way). Aborts when a
 * torque is not finite, or exceeds tau_max with validated parameters.
 *   ./fuzz_libfuzzer -max_total_time=60 */
#include "test_util.h"

#include <stdint.h>
#include <stdlib.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  static controller c;
  static ctrl_params cp;
  static ctrl_input in;
  static ctrl_output out;
  real *fields = (real *)&in; /* the input struct is real arrays only */
  size_t nin = sizeof in / sizeof(real), k, off = 0;
  int i, valid;
  t_init(&c, &cp);
  t_nominal_input(&c, &in);
  for (k = 0; k < nin && off + sizeof(real) <= size; ++k, off += sizeof(real))
    memcpy(&fields[k], data + off, sizeof(real));
  if (off + 4 * sizeof(real) <= size) {
    memcpy(&cp.kp[0], data + off, sizeof(real));
    memcpy(&cp.ki[1], data + off + sizeof(real), sizeof(real));
    memcpy(&cp.tau_max[2], data + off + 2 * sizeof(real), sizeof(real));
    memcpy(&cp.dt, data + off + 3 * sizeof(real), sizeof(real));
  }
  valid = MA(ctrl_commit)(&c, &cp) == MA_CTRL_OK;
  for (k = 0; k < 3; ++k) {
    MA(ctrl_step)(&c, &in, &out);
    for (i = 0; i < MA_N; ++i) {
      if (!isfinite(out.tau[i])) abort();
      if (valid && fabs((double)out.tau[i]) > (double)cp.tau_max[i]) abort();
    }
  }
  return 0;
}
