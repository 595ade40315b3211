/* test_law.c: each term of the hybrid law (7) as computed by ctrl_step against reference values
 * computed through the Python model (tests/make_vectors.py writes MULTIARM_VECTORS_HEADER):
 * z_c, R_a, u_c, h_c, manipulability, tau_pm (= tau_p + tau_m), tau_f, tau, the force integral
 * after the step, and the SATURATED / DAMPED / INTEGRAL_CLAMPED flags. */
#include "test_util.h"

#include MULTIARM_VECTORS_HEADER

#if MV_N != MA_N || MV_NU != MA_NU || MV_R != MA_R
#error "the reference vectors are for another model"
#endif

static controller c;
static ctrl_params cp;
static ctrl_input in;
static ctrl_output out;

static void load(real *dst, const double *src, int n) {
  int i;
  for (i = 0; i < n; ++i) dst[i] = (real)src[i];
}

static double compare(const char *cname, const char *what, const real *got, const double *ref,
                      int n, double floor_) {
  real r[MV_NU + MV_N + 9];
  double e;
  load(r, ref, n);
  e = t_rel_err(got, r, n, floor_);
  CHECK(e < T_TOL, "%s: %s relative error %g", cname, what, e);
  return e;
}

int main(void) {
  int k, i;
  double worst = 0.0;
  CHECK(MV_NCASES > 0, "%d reference cases: nothing to compare", MV_NCASES);
  for (k = 0; k < MV_NCASES; ++k) {
    const mv_case *v = &mv_cases[k];
    int rc;
    unsigned mask = MA_CTRL_SATURATED | MA_CTRL_DAMPED | MA_CTRL_INTEGRAL_CLAMPED;
    double e[9];
    t_init(&c, &cp);
    load(cp.kp, v->kp, MA_NU);
    load(cp.kd, v->kd, MA_NU);
    load(cp.kf, v->kf, MA_NU);
    load(cp.ki, v->ki, MA_NU);
    load(cp.kv, v->kv, MA_NU);
    for (i = 0; i < 6; ++i) cp.s_e[i] = v->s_e[i];
    for (i = 0; i < MA_NU - 6; ++i) cp.s_i[i] = v->s_i[i];
    load(cp.R_e, v->R_e, 9);
    cp.dt = (real)v->dt;
    load(cp.tau_max, v->tau_max, MA_N);
    load(cp.integral_max, v->integral_max, MA_NU);
    cp.manipulability_min = (real)v->manipulability_min;
    cp.damping = (real)v->damping;
    rc = MA(ctrl_commit)(&c, &cp);
    CHECK(rc == MA_CTRL_OK, "%s: validate %d", v->name, rc);
    load(c.integral, v->integral0, MA_NU);
    load(in.theta, v->theta, MA_N);
    load(in.dtheta, v->dtheta, MA_N);
    load(in.f_h, v->f_h, MA_NU);
    load(in.z_d, v->z_d, MA_NU);
    load(in.u_d, v->u_d, MA_NU);
    load(in.du_d, v->du_d, MA_NU);
    load(in.h_d, v->h_d, MA_NU);
    rc = MA(ctrl_step)(&c, &in, &out);
    CHECK(rc == MA_CTRL_OK, "%s: step rc %d fault %d", v->name, rc, out.fault);
    CHECK((out.status & mask) == v->status, "%s: status %u, expected %u", v->name,
          out.status & mask, v->status);
    e[0] = compare(v->name, "z_c", out.z_c, v->z_c, MA_NU, 1.0);
    e[1] = compare(v->name, "R_a", out.R_a, v->R_a, 9, 1.0);
    e[2] = compare(v->name, "u_c", out.u_c, v->u_c, MA_NU, 1.0);
    e[3] = compare(v->name, "h_c", out.h_c, v->h_c, MA_NU, 1.0);
    e[4] = compare(v->name, "manipulability", out.manipulability, v->manipulability, MA_R, 1e-3);
    e[5] = compare(v->name, "tau_pm", out.tau_pm, v->tau_pm, MA_N, 1.0);
    e[6] = compare(v->name, "tau_f", out.tau_f, v->tau_f, MA_N, 1.0);
    e[7] = compare(v->name, "tau", out.tau, v->tau, MA_N, 1.0);
    e[8] = compare(v->name, "integral", c.integral, v->integral, MA_NU, 1e-3);
    printf("%-30s z_c %.1e R_a %.1e u_c %.1e h_c %.1e w %.1e tau_pm %.1e tau_f %.1e "
           "tau %.1e int %.1e\n", v->name, e[0], e[1], e[2], e[3], e[4], e[5], e[6], e[7], e[8]);
    for (i = 0; i < 9; ++i) worst = (e[i] > worst || e[i] != e[i]) ? e[i] : worst; /* NaN sticks */
  }
  printf("worst relative error %.2e (tolerance %.0e)\n", worst, T_TOL);
  return t_report("test_law");
}
