/* bench_kernels.c: one set of per-arm kernels emitted by CasADi's CodeGenerator, behind the
 * uniform table of bench.h (issue 15).
 *
 * A set named K is the CasADi C file $(GEN)/kernels/K.c with the Functions K_bundle (q, qd ->
 * T, J, Jdot_qdot, D, E), K_DE (q, qd -> D, E), K_D (q -> D), K_E (q, qd -> E) and K_ID (q, qd,
 * qdd -> tau). Two sets are benchmarked, emitted with the same CodeGenerator options and compiled
 * at the same flags: pcg_* (Pinocchio's templates on casadi::SX, by pin_codegen.cpp) and gen_*
 * (the generator's own per-arm model, by generator/bench/pin_codegen.py).
 *
 * Compiled once per set with -DBENCH_KSET=K '-DBENCH_KSET_HEADER="K.h"'; a constructor
 * registers the table with the harness.
 */
#include <stdlib.h>

#include "bench.h"
#include BENCH_KSET_HEADER

#define CAT_(a, b) a##b
#define CAT(a, b) CAT_(a, b)
#define KF(f) CAT(BENCH_KSET, CAT(_, f))
#define STR_(x) #x
#define STR(x) STR_(x)

typedef struct {
  const double *arg[8];
  double *res[8];
  int iw[64];
  double *w;
} kctx;

static void *create(void) {
  int a, r, iw, w, most = 0;
  kctx *c = (kctx *)calloc(1, sizeof *c);
  if (!c) return NULL;
  KF(bundle_work)(&a, &r, &iw, &w); most = w > most ? w : most;
  KF(DE_work)(&a, &r, &iw, &w); most = w > most ? w : most;
  KF(D_work)(&a, &r, &iw, &w); most = w > most ? w : most;
  KF(E_work)(&a, &r, &iw, &w); most = w > most ? w : most;
  KF(ID_work)(&a, &r, &iw, &w); most = w > most ? w : most;
  c->w = (double *)calloc((size_t)most + 1, sizeof(double));
  if (!c->w) {
    free(c);
    return NULL;
  }
  return c;
}

static void bundle(void *vc, const double *q, const double *qd, double *T, double *J,
                   double *Jdqd, double *D, double *E) {
  kctx *c = (kctx *)vc;
  c->arg[0] = q; c->arg[1] = qd;
  c->res[0] = T; c->res[1] = J; c->res[2] = Jdqd; c->res[3] = D; c->res[4] = E;
  KF(bundle)(c->arg, c->res, c->iw, c->w, 0);
}

static void de(void *vc, const double *q, const double *qd, double *D, double *E) {
  kctx *c = (kctx *)vc;
  c->arg[0] = q; c->arg[1] = qd;
  c->res[0] = D; c->res[1] = E;
  KF(DE)(c->arg, c->res, c->iw, c->w, 0);
}

static void d_then_e(void *vc, const double *q, const double *qd, double *D, double *E) {
  kctx *c = (kctx *)vc;
  c->arg[0] = q;
  c->res[0] = D;
  KF(D)(c->arg, c->res, c->iw, c->w, 0);
  c->arg[1] = qd;
  c->res[0] = E;
  KF(E)(c->arg, c->res, c->iw, c->w, 0);
}

static void id(void *vc, const double *q, const double *qd, const double *qdd, double *tau) {
  kctx *c = (kctx *)vc;
  c->arg[0] = q; c->arg[1] = qd; c->arg[2] = qdd;
  c->res[0] = tau;
  KF(ID)(c->arg, c->res, c->iw, c->w, 0);
}

static bench_kernels table = {STR(BENCH_KSET), 0, create, bundle, de, d_then_e, id};

__attribute__((constructor)) static void register_kernels(void) {
  table.n = (int)KF(DE_sparsity_in)(0)[0]; /* q is n x 1 */
  bench_register_kernels(&table);
}
