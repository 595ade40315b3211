/* runtime_math.c: rotations (exp and log on SO(3), the rotation error), the selection of
 * one 3-vector by a frame, for the law's object-space part, and the symmetric eigen-decomposition
 * the identifications solve with. */
#include "runtime_internal.h"

/* R (column-major 3x3) times x, or its transpose. */
static void rot(const real *R, const real *x, real *y) {
  int i;
  for (i = 0; i < 3; ++i) y[i] = R[i] * x[0] + R[i + 3] * x[1] + R[i + 6] * x[2];
}

static void rot_t(const real *R, const real *x, real *y) {
  int i;
  for (i = 0; i < 3; ++i) y[i] = R[3 * i] * x[0] + R[3 * i + 1] * x[1] + R[3 * i + 2] * x[2];
}

/* exp([phi]x), Rodrigues, column-major: R = I + a K + b K^2 with K = [phi]x, written out as
 * R = (1 - b t^2) I + b phi phi^T + a K (K^2 = phi phi^T - t^2 I; no 3 x 3 product). */
static void exp_so3(const real *phi, real *R) {
  const real t2 = phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2];
  const real t = M_(sqrt)(t2);
  real a, b, d;
  int i, j;
  if (t < C_(1e-6)) {
    a = C_(1.0) - t2 / C_(6.0);
    b = C_(0.5) - t2 / C_(24.0);
  } else {
    a = M_(sin)(t) / t;
    b = (C_(1.0) - M_(cos)(t)) / t2;
  }
  d = C_(1.0) - b * t2;
  for (j = 0; j < 3; ++j)
    for (i = 0; i < 3; ++i) R[i + 3 * j] = b * phi[i] * phi[j] + (i == j ? d : C_(0.0));
  R[1] += a * phi[2]; R[2] -= a * phi[1];
  R[3] -= a * phi[2]; R[5] += a * phi[0];
  R[6] += a * phi[1]; R[7] -= a * phi[0];
}

/* Rotation vector of R (angle < pi). */
static void log_so3(const real *R, real *phi) {
  real v[3], s, c, theta, k;
  int i;
  v[0] = C_(0.5) * (R[5] - R[7]);
  v[1] = C_(0.5) * (R[6] - R[2]);
  v[2] = C_(0.5) * (R[1] - R[3]);
  s = M_(sqrt)(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  c = C_(0.5) * (R[0] + R[4] + R[8] - C_(1.0));
  if (c > C_(1.0)) c = C_(1.0);
  if (c < C_(-1.0)) c = C_(-1.0);
  if (c >= C_(0.0)) {
    /* theta <= pi/2: the axis from the antisymmetric part, v = sin(theta) a. Below 0.01 rad
     * (every tracking error) theta / sin(theta) = asin(s) / s by its series to s^6 (the next
     * term, 35 s^8 / 1152, is 3e-18 there), without the atan2 (a quarter of the rotation
     * error's cost); above it theta = atan2(s, c). */
    if (s < C_(1e-2)) {
      const real s2 = s * s;
      k = C_(1.0) + s2 * (C_(1.0) / C_(6.0) + s2 * (C_(3.0) / C_(40.0) + s2 * C_(5.0) / C_(112.0)));
    } else {
      k = M_(atan2)(s, c) / s;
    }
    for (i = 0; i < 3; ++i) phi[i] = k * v[i];
    return;
  }
  theta = M_(atan2)(s, c);
  {
    /* theta > pi/2: v = sin(theta) a loses the axis as theta -> pi, but the symmetric part
     * does not: (R + R^T) / 2 = c I + (1 - c) a a^T. Take the largest diagonal entry for the
     * pivot a_p, the other components from the off-diagonal entries, and the sign of a from v
     * (either sign is right at theta = pi exactly). */
    real a[3], n2, dot;
    int p = 0, j;
    for (i = 1; i < 3; ++i) if (R[4 * i] > R[4 * p]) p = i;
    a[p] = M_(sqrt)(M_(fmax)((R[4 * p] - c) / (C_(1.0) - c), C_(0.0)));
    for (j = 0; j < 3; ++j)
      if (j != p) a[j] = (R[p + 3 * j] + R[j + 3 * p]) / (C_(2.0) * (C_(1.0) - c) * a[p]);
    n2 = M_(sqrt)(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
    dot = a[0] * v[0] + a[1] * v[1] + a[2] * v[2];
    k = (dot < C_(0.0) ? -theta : theta) / n2;
    for (i = 0; i < 3; ++i) phi[i] = k * a[i];
  }
}

/* Rotation-error vector log(exp(phi_d) R_c^T) (world axes), R_c = exp(phi_c) unless given
 * (R_c non-NULL: the measured rotation itself, which the sensor map already has for the object,
 * so its phi_c is not read). */
void MA(rt_rotation_error)(const real *phi_d, const real *phi_c, const real *R_c, real *e) {
  real Rd[9], Rx[9], Re[9];
  const real *Rc = R_c;
  int i, j, m;
  exp_so3(phi_d, Rd);
  if (!Rc) {
    exp_so3(phi_c, Rx);
    Rc = Rx;
  }
  for (j = 0; j < 3; ++j) {
    for (i = 0; i < 3; ++i) {
      real acc = C_(0.0);
      for (m = 0; m < 3; ++m) acc += Rd[i + 3 * m] * Rc[j + 3 * m];
      Re[i + 3 * j] = acc;
    }
  }
  log_so3(Re, e);
}

/* y = R diag(s) R^T x for one 3-vector; selected = 1 keeps the direction. */
void MA(rt_select3)(const real *R, const int *s, const real *x, real *y) {
  real t[3];
  int i;
  rot_t(R, x, t);
  for (i = 0; i < 3; ++i) t[i] = s[i] ? t[i] : C_(0.0);
  rot(R, t, y);
}

/* Eigen-decomposition of a symmetric n x n, n <= 4 (column-major, overwritten) by cyclic Jacobi
 * rotations: eigenvalues lam, eigenvectors in the columns of v. A' = J^T A J with
 * J(:,p) = c e_p - s e_q, J(:,q) = s e_p + c e_q, t = tan = sgn(th) / (|th| + sqrt(th^2 + 1)),
 * th = (a_qq - a_pp) / (2 a_pq), which zeros a_pq. Converges quadratically; 50 sweeps bound. */
void MA(rt_sym_eig)(real *a, real *v, real *lam, int n) {
  int sweep, p, q, k;
  for (k = 0; k < n * n; ++k) v[k] = (k % (n + 1) == 0) ? C_(1.0) : C_(0.0);
  for (sweep = 0; sweep < 50; ++sweep) {
    real off = C_(0.0), diag = C_(0.0);
    for (p = 0; p < n; ++p) {
      diag += a[(n + 1) * p] * a[(n + 1) * p];
      for (q = p + 1; q < n; ++q) off += a[p + n * q] * a[p + n * q];
    }
    if (!(off > C_(1e-30) * diag)) break;
    for (p = 0; p < n - 1; ++p) {
      for (q = p + 1; q < n; ++q) {
        real apq = a[p + n * q], th, t, cs, sn;
        if (apq == C_(0.0)) continue;
        th = (a[(n + 1) * q] - a[(n + 1) * p]) / (C_(2.0) * apq);
        t = C_(1.0) / (M_(fabs)(th) + M_(sqrt)(th * th + C_(1.0)));
        if (th < C_(0.0)) t = -t;
        cs = C_(1.0) / M_(sqrt)(t * t + C_(1.0));
        sn = t * cs;
        for (k = 0; k < n; ++k) { /* columns p, q */
          real akp = a[k + n * p], akq = a[k + n * q];
          a[k + n * p] = cs * akp - sn * akq;
          a[k + n * q] = sn * akp + cs * akq;
        }
        for (k = 0; k < n; ++k) { /* rows p, q */
          real apk = a[p + n * k], aqk = a[q + n * k];
          a[p + n * k] = cs * apk - sn * aqk;
          a[q + n * k] = sn * apk + cs * aqk;
        }
        for (k = 0; k < n; ++k) {
          real vkp = v[k + n * p], vkq = v[k + n * q];
          v[k + n * p] = cs * vkp - sn * vkq;
          v[k + n * q] = sn * vkp + cs * vkq;
        }
      }
    }
  }
  for (p = 0; p < n; ++p) lam[p] = a[(n + 1) * p];
}
