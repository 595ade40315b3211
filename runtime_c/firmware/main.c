/* main.c: the controller step on the target, over a table of states made on the host.
 *
 * Built by generator/bench/firmware.py with -DMULTIARM_PREFIX=... (as the runtime) and
 * -I<build folder> for fw_states.h, which holds FW_STATES rows of
 *   theta (n), dtheta (n), f_h, z_d, u_d, du_d, h_d (6r each)
 * in the model's precision (hex literals: the host's values exactly). For each row, in order
 * on one controller from ctrl_init (the integral carries over as in a run), ctrl_step runs
 * between two reads of SysTick, which counts the processor clock; under QEMU -icount the
 * clock is the instruction count, so the host turns ticks into instructions. Everything is
 * kept in RAM until the last step, so that the stack high-water mark is that of init, commit
 * and the steps alone; then it prints, through semihosting, one line per step with rc, status,
 * fault, ticks and the torques as IEEE-754 bit patterns in hex (nothing lost), the sizes and
 * the stack. The line grammar is parsed by generator/bench/firmware.py.
 *
 * With -DFW_SPLIT=1 the same table runs in split mode (one board per arm, runtime_board.c): r
 * board structs in this one image, each step every board's board_step_measure, then every
 * board's board_step_torque on all the messages (as r boards would, one message round apart).
 * A step's ticks are then those of the slowest board (its measure + torque, each read alone):
 * the boards run in parallel; its torques are the boards' rows, rc / status / fault their OR. */
#include <string.h>

#include "multiarm_runtime.h"
#include "semihosting.h"
#include "startup.h"
#include "fw_states.h"

#define FW_SYST_CSR (*(volatile unsigned long *)0xE000E010u)
#define FW_SYST_RVR (*(volatile unsigned long *)0xE000E014u)
#define FW_SYST_CVR (*(volatile unsigned long *)0xE000E018u)
#define FW_SYST_MASK 0xFFFFFFul /* SysTick counts down, 24 bits */

#define FW_REAL_BYTES ((int)sizeof(MA(real)))

#ifndef FW_SPLIT
#define FW_SPLIT 0
#endif

#if FW_SPLIT
static MA(board) boards[MA_R];
static MA(ctrl_scratch) scratch; /* the boards step in turn here: one scratch serves all */
static MA(board_input) bin[MA_R];
static MA(board_output) bout;
static MA(msg_up) msg[MA_R];
static const int fw_offsets[MA_R] = MA_DIM(ARM_OFFSETS);
static const int fw_joints[MA_R] = MA_DIM(ARM_JOINTS);
#define FW_CONTROLLER_BYTES sizeof boards
#define FW_SCRATCH_BYTES sizeof scratch
#define FW_INPUT_BYTES sizeof bin
#define FW_OUTPUT_BYTES (sizeof bout + sizeof msg)
#else
static MA(controller) ctrl;
static MA(ctrl_scratch) scratch;
static MA(ctrl_input) in;
static MA(ctrl_output) out;
#define FW_CONTROLLER_BYTES sizeof ctrl
#define FW_SCRATCH_BYTES sizeof scratch
#define FW_INPUT_BYTES sizeof in
#define FW_OUTPUT_BYTES sizeof out
#endif
static MA(ctrl_params) params; /* the defaults, committed once */
static MA(real) tau[FW_STATES][MA_N];
static unsigned long ticks[FW_STATES];
static int rcs[FW_STATES], faults[FW_STATES];
static unsigned statuses[FW_STATES];

/* ---- printing (main only): a line buffer, decimal and hex fields ---- */
static char line[64 + 17 * MA_N];
static int used;

static void put_text(const char *s) {
  while (*s && used < (int)sizeof line - 1) line[used++] = *s++;
}

static void put_decimal(unsigned long v) {
  char digits[12];
  int k = 0;
  do {
    digits[k++] = (char)('0' + (int)(v % 10u));
    v /= 10u;
  } while (v && k < (int)sizeof digits);
  while (k > 0 && used < (int)sizeof line - 1) line[used++] = digits[--k];
}

static void put_hex(const unsigned char *bytes, int size) {
  static const char hex[] = "0123456789abcdef";
  int k;
  for (k = size - 1; k >= 0 && used < (int)sizeof line - 2; --k) { /* little-endian */
    line[used++] = hex[bytes[k] >> 4];
    line[used++] = hex[bytes[k] & 15];
  }
}

static void put_field(const char *name, unsigned long v) {
  put_text(" ");
  put_text(name);
  put_text("=");
  put_decimal(v);
}

static void flush_line(void) {
  line[used++] = '\n';
  line[used] = '\0';
  fw_write0(line);
  used = 0;
}

static unsigned long systick_read(void) { return FW_SYST_CVR & FW_SYST_MASK; }

#if FW_SPLIT
/* Board i's input of table row `row`: its arm's joints and wrench, the shared references. */
static void board_input_of(const MA(real) *row, int i, MA(board_input) *b) {
  memcpy(b->theta, row + fw_offsets[i], (size_t)fw_joints[i] * sizeof(MA(real)));
  memcpy(b->dtheta, row + MA_N + fw_offsets[i], (size_t)fw_joints[i] * sizeof(MA(real)));
  memcpy(b->f_h, row + 2 * MA_N + 6 * i, sizeof b->f_h);
  memcpy(b->z_d, row + 2 * MA_N + MA_NU, sizeof b->z_d);
  memcpy(b->u_d, row + 2 * MA_N + 2 * MA_NU, sizeof b->u_d);
  memcpy(b->du_d, row + 2 * MA_N + 3 * MA_NU, sizeof b->du_d);
  memcpy(b->h_d, row + 2 * MA_N + 4 * MA_NU, sizeof b->h_d);
}

/* Every board's step on row k: the torques into tau[k], the slowest board's ticks. */
static void split_step(int k, unsigned long overhead) {
  const MA(msg_up) *msgs[MA_R];
  unsigned long t0, t1, board_ticks[MA_R];
  int i;
  rcs[k] = 0;
  statuses[k] = 0u;
  faults[k] = 0;
  ticks[k] = 0ul;
  for (i = 0; i < MA_R; ++i) {
    board_input_of(fw_states[k], i, &bin[i]);
    t0 = systick_read();
    rcs[k] |= MA(board_step_measure)(&boards[i], &bin[i], &msg[i]);
    t1 = systick_read();
    board_ticks[i] = (t0 - t1) & FW_SYST_MASK;
    msgs[i] = &msg[i];
  }
  for (i = 0; i < MA_R; ++i) {
    t0 = systick_read();
    rcs[k] |= MA(board_step_torque)(&boards[i], &bin[i], msgs, &bout);
    t1 = systick_read();
    /* two readings' overhead per board, one taken out by the host: take out the other here */
    board_ticks[i] += ((t0 - t1) & FW_SYST_MASK) - overhead;
    if (board_ticks[i] > ticks[k]) ticks[k] = board_ticks[i];
    memcpy(tau[k] + fw_offsets[i], bout.tau, (size_t)fw_joints[i] * sizeof(MA(real)));
    statuses[k] |= bout.status;
    faults[k] |= bout.fault;
  }
}
#endif

int main(void) {
  unsigned long t0, t1, sp, low, overhead;
  int k, j;
  FW_SYST_RVR = FW_SYST_MASK;
  FW_SYST_CVR = 0u;
  FW_SYST_CSR = 5u; /* enabled, processor clock, no interrupt */
  t0 = systick_read();
  t1 = systick_read();
  overhead = (t0 - t1) & FW_SYST_MASK;
  __asm__ volatile("mov %0, sp" : "=r"(sp));
  MA(ctrl_defaults)(&params);
#if FW_SPLIT
  for (j = 0; j < MA_R; ++j) {
    if (MA(board_init)(&boards[j], j, &scratch) != MA_CTRL_OK ||
        MA(ctrl_commit)(&boards[j].c, &params) != MA_CTRL_OK) {
      fw_write0("FW error board_init / ctrl_commit refused the defaults\n");
      return 2;
    }
  }
  for (k = 0; k < FW_STATES; ++k) split_step(k, overhead);
#else
  if (MA(ctrl_init)(&ctrl, &scratch) != MA_CTRL_OK || MA(ctrl_commit)(&ctrl, &params) != MA_CTRL_OK) {
    fw_write0("FW error ctrl_init / ctrl_commit refused the defaults\n");
    return 2;
  }
  for (k = 0; k < FW_STATES; ++k) {
    const MA(real) *row = fw_states[k];
    memcpy(in.theta, row, sizeof in.theta);
    memcpy(in.dtheta, row + MA_N, sizeof in.dtheta);
    memcpy(in.f_h, row + 2 * MA_N, sizeof in.f_h);
    memcpy(in.z_d, row + 2 * MA_N + MA_NU, sizeof in.z_d);
    memcpy(in.u_d, row + 2 * MA_N + 2 * MA_NU, sizeof in.u_d);
    memcpy(in.du_d, row + 2 * MA_N + 3 * MA_NU, sizeof in.du_d);
    memcpy(in.h_d, row + 2 * MA_N + 4 * MA_NU, sizeof in.h_d);
    t0 = systick_read();
    rcs[k] = MA(ctrl_step)(&ctrl, &in, &out);
    t1 = systick_read();
    ticks[k] = (t0 - t1) & FW_SYST_MASK;
    memcpy(tau[k], out.tau, sizeof out.tau);
    statuses[k] = out.status;
    faults[k] = out.fault;
  }
#endif
  low = fw_stack_low_water();

  put_text("FW begin");
  put_field("states", FW_STATES);
  put_field("n", MA_N);
  put_field("real_bytes", (unsigned long)FW_REAL_BYTES);
  flush_line();
  put_text("FW sizes");
  put_field("controller", FW_CONTROLLER_BYTES);
  put_field("scratch", FW_SCRATCH_BYTES);
  put_field("input", FW_INPUT_BYTES);
  put_field("output", FW_OUTPUT_BYTES);
  put_field("table", sizeof fw_states);
  put_field("results", sizeof tau + sizeof ticks + sizeof rcs + sizeof faults + sizeof statuses);
  flush_line();
  put_text("FW stack");
  put_field("size", fw_stack_top() - fw_stack_limit());
  put_field("used", fw_stack_top() - low);
  put_field("below_main", sp - low);
  flush_line();
  put_text("FW overhead");
  put_field("ticks", overhead);
  flush_line();
  for (k = 0; k < FW_STATES; ++k) {
    put_text("FW step");
    put_field("k", (unsigned long)k);
    put_field("rc", (unsigned long)rcs[k]);
    put_field("status", statuses[k]);
    put_field("fault", (unsigned long)faults[k]);
    put_field("ticks", ticks[k]);
    put_text(" tau=");
    for (j = 0; j < MA_N; ++j) {
      if (j) put_text(",");
      put_hex((const unsigned char *)&tau[k][j], FW_REAL_BYTES);
    }
    flush_line();
  }
  put_text("FW end");
  flush_line();
  return 0;
}
