/* split_boards.c: the split step (one board per arm) against the single-board ctrl_step, run
 * by tests/test_split.py. r processes (fork), one per arm, each with its own board struct and
 * only its arm's joints and wrist wrench, exchange only <prefix>_msg_up datagrams over Unix
 * socket pairs (one per pair of boards) and write their torques into shared memory; the parent
 * replays the same inputs through ctrl_step.
 *
 *   split_boards PARAMS STEPS OUT K DROP_STEP DROP_ARM MODE
 * PARAMS: the bytes of a configured <prefix>_controller (parameters, reset state); STEPS: K
 * records of doubles theta[N], dtheta[N], f_h[NU], z_d, u_d, du_d, h_d [NU each], R_e[9];
 * MODE 0: every message delivered; 1: arm DROP_ARM's message of step DROP_STEP not delivered
 * (its slot stays empty: a 1-byte datagram); 2: the same message delivered stale (the previous
 * step's again). OUT: doubles single tau[K][N], split tau[K][N], split fault[K][R], split
 * status[K][R], then ctrl_step's safe output tau[N] and z_c[NU] at DROP_STEP (latched fault).
 * Test code: POSIX, stdio and heap are fine here (not in the runtime). */
#define _DEFAULT_SOURCE
#include "multiarm_runtime.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

typedef MA(real) real;
enum { R = MA_R, N = MA_N, NU = MA_NU, REC = 2 * MA_N + 4 * MA_NU + MA_NU + 9 };
#define MSG_SIZE MA_DIM(MSG_UP_SIZE)

static const int offsets[R] = MA_DIM(ARM_OFFSETS);
static const int joints[R] = MA_DIM(ARM_JOINTS);

static void *read_file(const char *path, size_t *size) {
  FILE *f = fopen(path, "rb");
  void *buf;
  long n;
  if (!f) { perror(path); exit(2); }
  fseek(f, 0, SEEK_END);
  n = ftell(f);
  fseek(f, 0, SEEK_SET);
  buf = malloc((size_t)n);
  if (!buf || fread(buf, 1, (size_t)n, f) != (size_t)n) { perror(path); exit(2); }
  fclose(f);
  *size = (size_t)n;
  return buf;
}

static void ctrl_input_of(const double *rec, MA(ctrl_input) *in) {
  memcpy(in->theta, rec, sizeof in->theta);
  memcpy(in->dtheta, rec + N, sizeof in->dtheta);
  memcpy(in->f_h, rec + 2 * N, sizeof in->f_h);
  memcpy(in->z_d, rec + 2 * N + NU, sizeof in->z_d);
  memcpy(in->u_d, rec + 2 * N + 2 * NU, sizeof in->u_d);
  memcpy(in->du_d, rec + 2 * N + 3 * NU, sizeof in->du_d);
  memcpy(in->h_d, rec + 2 * N + 4 * NU, sizeof in->h_d);
}

/* Board `arm`'s input: its own arm's slice only, and the references. */
static void board_input_of(const double *rec, int arm, MA(board_input) *in) {
  const int o = offsets[arm], n = joints[arm];
  memcpy(in->theta, rec + o, (size_t)n * sizeof(real));
  memcpy(in->dtheta, rec + N + o, (size_t)n * sizeof(real));
  memcpy(in->f_h, rec + 2 * N + 6 * arm, 6 * sizeof(real));
  memcpy(in->z_d, rec + 2 * N + NU, sizeof in->z_d);
  memcpy(in->u_d, rec + 2 * N + 2 * NU, sizeof in->u_d);
  memcpy(in->du_d, rec + 2 * N + 3 * NU, sizeof in->du_d);
  memcpy(in->h_d, rec + 2 * N + 4 * NU, sizeof in->h_d);
}

/* *dst = *src, a controller recorded in another process, with this process's scratch and no
 * calibration in progress (the recorded pointers are the other process's). */
static void adopt(MA(controller) *dst, const MA(controller) *src, MA(ctrl_scratch) *scratch) {
  *dst = *src;
  dst->scratch = scratch;
  dst->tare = NULL;
  dst->ident = NULL;
  dst->fid = NULL;
}

/* One board's whole run: measure, send to every other board, receive theirs, torque. */
static void run_board(int arm, const MA(controller) *params, const double *steps, int k_steps,
                      int socks[R][R], int drop_step, int drop_arm, int mode, double *tau_out,
                      double *fault_out, double *status_out) {
  static MA(board) b;
  static MA(ctrl_scratch) scratch;
  MA(board_input) in;
  MA(board_output) out;
  MA(msg_up) mine, prev, theirs[R];
  const MA(msg_up) *msgs[R];
  real R_e[9];
  int k, j, i;
  memset(&prev, 0, sizeof prev);
  if (MA(board_init)(&b, arm, &scratch) != MA_CTRL_OK) exit(3);
  adopt(&b.c, params, &scratch);
  for (k = 0; k < k_steps; ++k) {
    const double *rec = steps + (size_t)k * REC;
    const int dropping = arm == drop_arm && k == drop_step;
    memcpy(R_e, rec + 2 * N + 5 * NU, sizeof R_e);
    MA(ctrl_set_contact_frame)(&b.c, R_e);
    board_input_of(rec, arm, &in);
    MA(board_step_measure)(&b, &in, &mine);
    for (j = 0; j < R; ++j) {
      const char empty = 0;
      if (j == arm) continue;
      if (dropping && mode == 1) {
        if (send(socks[arm][j], &empty, 1, 0) != 1) exit(4);
      } else if (send(socks[arm][j], dropping && mode == 2 ? &prev : &mine, MSG_SIZE, 0) !=
                 (ssize_t)MSG_SIZE) {
        exit(4);
      }
    }
    for (j = 0; j < R; ++j) {
      if (j == arm) {
        msgs[j] = &mine;
        continue;
      }
      msgs[j] = recv(socks[arm][j], &theirs[j], sizeof theirs[j], 0) == (ssize_t)MSG_SIZE
                    ? &theirs[j]
                    : NULL;
    }
    MA(board_step_torque)(&b, &in, msgs, &out);
    for (i = 0; i < joints[arm]; ++i) tau_out[(size_t)k * N + (size_t)(offsets[arm] + i)] = out.tau[i];
    fault_out[(size_t)k * R + (size_t)arm] = out.fault;
    status_out[(size_t)k * R + (size_t)arm] = out.status;
    prev = mine;
  }
}

int main(int argc, char **argv) {
  static MA(controller) params, single, faulted;
  static MA(ctrl_scratch) scratch; /* the single board's and its faulted twin's */
  MA(ctrl_input) in;
  MA(ctrl_output) out;
  real R_e[9];
  size_t psize, ssize, total;
  void *pbuf;
  double *steps, *shared, *single_tau, *split_tau, *split_fault, *split_status, *hold, *z_hold;
  int k_steps, drop_step, drop_arm, mode, k, i, j, status;
  int socks[R][R];
  FILE *f;
  if (argc != 8) { fprintf(stderr, "usage: see split_boards.c\n"); return 2; }
  k_steps = atoi(argv[4]);
  drop_step = atoi(argv[5]);
  drop_arm = atoi(argv[6]);
  mode = atoi(argv[7]);
  pbuf = read_file(argv[1], &psize);
  if (psize != sizeof params) { fprintf(stderr, "params: %zu bytes, not %zu\n", psize, sizeof params); return 2; }
  memcpy(&params, pbuf, sizeof params);
  steps = read_file(argv[2], &ssize);
  if (ssize != (size_t)k_steps * REC * sizeof(double)) { fprintf(stderr, "steps: size\n"); return 2; }
  total = (size_t)k_steps * (2 * N + 2 * R) + N + NU;
  shared = mmap(NULL, total * sizeof(double), PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS,
                -1, 0);
  if (shared == MAP_FAILED) { perror("mmap"); return 2; }
  memset(shared, 0, total * sizeof(double));
  single_tau = shared;
  split_tau = single_tau + (size_t)k_steps * N;
  split_fault = split_tau + (size_t)k_steps * N;
  split_status = split_fault + (size_t)k_steps * R;
  hold = split_status + (size_t)k_steps * R;
  z_hold = hold + N;
  /* the boards: a datagram socket pair per pair of boards */
  for (i = 0; i < R; ++i)
    for (j = i + 1; j < R; ++j) {
      int sv[2];
      if (socketpair(AF_UNIX, SOCK_DGRAM, 0, sv) != 0) { perror("socketpair"); return 2; }
      socks[i][j] = sv[0];
      socks[j][i] = sv[1];
    }
  for (i = 0; i < R; ++i) {
    pid_t pid = fork();
    if (pid < 0) { perror("fork"); return 2; }
    if (pid == 0) {
      run_board(i, &params, steps, k_steps, socks, drop_step, drop_arm, mode, split_tau,
                split_fault, split_status);
      _exit(0);
    }
  }
  /* the single board, on the same inputs */
  adopt(&single, &params, &scratch);
  for (k = 0; k < k_steps; ++k) {
    const double *rec = steps + (size_t)k * REC;
    ctrl_input_of(rec, &in);
    memcpy(R_e, rec + 2 * N + 5 * NU, sizeof R_e);
    MA(ctrl_set_contact_frame)(&single, R_e);
    if (k == drop_step) {
      /* ctrl_step's safe output at this step, the fault latched */
      faulted = single; /* the same scratch: it carries nothing between steps */
      faulted.fault = MA_CTRL_FAULT_LINK;
      MA(ctrl_step)(&faulted, &in, &out);
      memcpy(hold, out.tau, sizeof out.tau);
      MA(ctrl_step)(&single, &in, &out);
      memcpy(z_hold, out.z_c, sizeof out.z_c);
    } else {
      MA(ctrl_step)(&single, &in, &out);
    }
    memcpy(single_tau + (size_t)k * N, out.tau, sizeof out.tau);
  }
  for (i = 0; i < R; ++i) {
    if (wait(&status) < 0 || !WIFEXITED(status) || WEXITSTATUS(status) != 0) {
      fprintf(stderr, "a board failed\n");
      return 1;
    }
  }
  f = fopen(argv[3], "wb");
  if (!f || fwrite(shared, sizeof(double), total, f) != total) { perror(argv[3]); return 2; }
  fclose(f);
  printf("msg_up %u bytes\n", (unsigned)MSG_SIZE);
  return 0;
}
