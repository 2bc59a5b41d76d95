/* A damped pendulum written by hand in CasADi's generated-code convention, to test
 * CompiledModel on what CasADi does not generate for the built-in models: the dense short
 * sparsity form, sparse Jacobian outputs, two- and three-output Jacobians, a row-vector output,
 * a failing status, a NaN, the 32-bit integer width (define casadi_int as int before this text)
 * and functions of the wrong shapes.
 *
 * x = [th, w], u = [tau]: th' = w, w' = -(g / l) sin th - b w + tau / (m l^2),
 * with g = 9.81, l = 0.5, b = 0.1, m = 2 (so 1 / (m l^2) = 2).
 */
#include <math.h>
#include <stddef.h>

#ifndef casadi_int
#define casadi_int long long int
#endif
#define casadi_real double

#define G_OVER_L 19.62
#define DAMPING 0.1
#define INPUT_GAIN 2.0

static const casadi_int sp_dense2[3] = {2, 1, 1};                 /* 2 x 1, short dense form */
static const casadi_int sp_dense1[5] = {1, 1, 0, 1, 0};           /* 1 x 1, regular form */
static const casadi_int sp_row2[6] = {1, 2, 0, 1, 2, 0};          /* 1 x 2, a row vector */
static const casadi_int sp_dense3[7] = {3, 1, 0, 3, 0, 1, 2};     /* 3 x 1 */
static const casadi_int sp_a[8] = {2, 2, 0, 1, 3, 1, 0, 1};       /* A: (1,0), (0,1), (1,1) */
static const casadi_int sp_b[5] = {2, 1, 0, 1, 1};                /* B: (1,0) */
static const casadi_int sp_sparse_x[5] = {2, 1, 0, 1, 0};         /* 2 x 1 with one nonzero */

static int work(casadi_int *sz_arg, casadi_int *sz_res, casadi_int *sz_iw, casadi_int *sz_w) {
  if (sz_arg) *sz_arg = 2;
  if (sz_res) *sz_res = 3;
  if (sz_iw) *sz_iw = 0;
  if (sz_w) *sz_w = 1;
  return 0;
}

static void value(const casadi_real *x, const casadi_real *u, casadi_real *xdot) {
  xdot[0] = x[1];
  xdot[1] = -G_OVER_L * sin(x[0]) - DAMPING * x[1] + INPUT_GAIN * (u ? u[0] : 0.0);
}

static void jac(const casadi_real *x, casadi_real *a, casadi_real *b) {
  if (a) { a[0] = -G_OVER_L * cos(x[0]); a[1] = 1.0; a[2] = -DAMPING; }
  if (b) b[0] = INPUT_GAIN;
}

/* How many memories of pend are checked out; the test reads it through `memories`. */
static int live = 0;

/* pend: (x 2x1, u 1x1) -> xdot 2x1 */
int pend(const casadi_real **arg, casadi_real **res, casadi_int *iw, casadi_real *w, int mem) {
  (void)iw; (void)w; (void)mem;
  if (res[0]) value(arg[0], arg[1], res[0]);
  return 0;
}
int pend_work(casadi_int *a, casadi_int *r, casadi_int *i, casadi_int *w) { return work(a, r, i, w); }
casadi_int pend_n_in(void) { return 2; }
casadi_int pend_n_out(void) { return 1; }
const casadi_int *pend_sparsity_in(casadi_int i) { return i == 0 ? sp_dense2 : i == 1 ? sp_dense1 : NULL; }
const casadi_int *pend_sparsity_out(casadi_int i) { return i == 0 ? sp_dense2 : NULL; }
int pend_checkout(void) { return live++; }
void pend_release(int mem) { (void)mem; live--; }
void pend_incref(void) {}
void pend_decref(void) {}

/* pend_jac3: (x, u) -> (xdot, A sparse, B sparse) */
int pend_jac3(const casadi_real **arg, casadi_real **res, casadi_int *iw, casadi_real *w, int mem) {
  (void)iw; (void)w; (void)mem;
  if (res[0]) value(arg[0], arg[1], res[0]);
  jac(arg[0], res[1], res[2]);
  return 0;
}
int pend_jac3_work(casadi_int *a, casadi_int *r, casadi_int *i, casadi_int *w) { return work(a, r, i, w); }
casadi_int pend_jac3_n_in(void) { return 2; }
casadi_int pend_jac3_n_out(void) { return 3; }
const casadi_int *pend_jac3_sparsity_in(casadi_int i) { return i == 0 ? sp_dense2 : sp_dense1; }
const casadi_int *pend_jac3_sparsity_out(casadi_int i) { return i == 0 ? sp_dense2 : i == 1 ? sp_a : sp_b; }

/* pend_jac2: (x, u) -> (A sparse, B sparse); no checkout/release (a memoryless function) */
int pend_jac2(const casadi_real **arg, casadi_real **res, casadi_int *iw, casadi_real *w, int mem) {
  (void)iw; (void)w; (void)mem;
  jac(arg[0], res[0], res[1]);
  return 0;
}
int pend_jac2_work(casadi_int *a, casadi_int *r, casadi_int *i, casadi_int *w) { return work(a, r, i, w); }
casadi_int pend_jac2_n_in(void) { return 2; }
casadi_int pend_jac2_n_out(void) { return 2; }
const casadi_int *pend_jac2_sparsity_in(casadi_int i) { return i == 0 ? sp_dense2 : sp_dense1; }
const casadi_int *pend_jac2_sparsity_out(casadi_int i) { return i == 0 ? sp_a : sp_b; }

/* pend_row: xdot as a 1 x 2 row vector */
int pend_row(const casadi_real **arg, casadi_real **res, casadi_int *iw, casadi_real *w, int mem) {
  return pend(arg, res, iw, w, mem);
}
int pend_row_work(casadi_int *a, casadi_int *r, casadi_int *i, casadi_int *w) { return work(a, r, i, w); }
casadi_int pend_row_n_in(void) { return 2; }
casadi_int pend_row_n_out(void) { return 1; }
const casadi_int *pend_row_sparsity_in(casadi_int i) { return i == 0 ? sp_dense2 : sp_dense1; }
const casadi_int *pend_row_sparsity_out(casadi_int i) { (void)i; return sp_row2; }

/* fails: status 3 when th > 1 (as generated code reports a failed inner solve) */
int fails(const casadi_real **arg, casadi_real **res, casadi_int *iw, casadi_real *w, int mem) {
  if (arg[0][0] > 1.0) return 3;
  return pend(arg, res, iw, w, mem);
}
int fails_work(casadi_int *a, casadi_int *r, casadi_int *i, casadi_int *w) { return work(a, r, i, w); }
casadi_int fails_n_in(void) { return 2; }
casadi_int fails_n_out(void) { return 1; }
const casadi_int *fails_sparsity_in(casadi_int i) { return i == 0 ? sp_dense2 : sp_dense1; }
const casadi_int *fails_sparsity_out(casadi_int i) { (void)i; return sp_dense2; }

/* gives_nan: sqrt(th) for th < 0 is NaN */
int gives_nan(const casadi_real **arg, casadi_real **res, casadi_int *iw, casadi_real *w, int mem) {
  (void)iw; (void)w; (void)mem;
  res[0][0] = sqrt(arg[0][0]);
  res[0][1] = 0.0;
  return 0;
}
int gives_nan_work(casadi_int *a, casadi_int *r, casadi_int *i, casadi_int *w) { return work(a, r, i, w); }
casadi_int gives_nan_n_in(void) { return 2; }
casadi_int gives_nan_n_out(void) { return 1; }
const casadi_int *gives_nan_sparsity_in(casadi_int i) { return i == 0 ? sp_dense2 : sp_dense1; }
const casadi_int *gives_nan_sparsity_out(casadi_int i) { (void)i; return sp_dense2; }

/* memories: (x, u) -> [number of checked-out memories of pend, 0] */
int memories(const casadi_real **arg, casadi_real **res, casadi_int *iw, casadi_real *w, int mem) {
  (void)arg; (void)iw; (void)w; (void)mem;
  res[0][0] = live;
  res[0][1] = 0.0;
  return 0;
}
int memories_work(casadi_int *a, casadi_int *r, casadi_int *i, casadi_int *w) { return work(a, r, i, w); }
casadi_int memories_n_in(void) { return 2; }
casadi_int memories_n_out(void) { return 1; }
const casadi_int *memories_sparsity_in(casadi_int i) { return i == 0 ? sp_dense2 : sp_dense1; }
const casadi_int *memories_sparsity_out(casadi_int i) { (void)i; return sp_dense2; }

/* Wrong shapes. */
#define SHAPED(NAME, N_IN, N_OUT, SP_IN, SP_OUT)                                                  \
  int NAME(const casadi_real **arg, casadi_real **res, casadi_int *iw, casadi_real *w, int mem) { \
    (void)arg; (void)res; (void)iw; (void)w; (void)mem; return 0;                                 \
  }                                                                                               \
  int NAME##_work(casadi_int *a, casadi_int *r, casadi_int *i, casadi_int *w) { return work(a, r, i, w); } \
  casadi_int NAME##_n_in(void) { return N_IN; }                                                   \
  casadi_int NAME##_n_out(void) { return N_OUT; }                                                 \
  const casadi_int *NAME##_sparsity_in(casadi_int i) { return SP_IN; }                            \
  const casadi_int *NAME##_sparsity_out(casadi_int i) { (void)i; return SP_OUT; }

SHAPED(three_inputs, 3, 1, (i == 0 ? sp_dense2 : sp_dense1), sp_dense2)
SHAPED(two_outputs, 2, 2, (i == 0 ? sp_dense2 : sp_dense1), sp_dense2)
SHAPED(x_of_three, 2, 1, (i == 0 ? sp_dense3 : sp_dense1), sp_dense2)
SHAPED(u_of_two, 2, 1, (i == 0 ? sp_dense2 : sp_dense2), sp_dense2)
SHAPED(sparse_x, 2, 1, (i == 0 ? sp_sparse_x : sp_dense1), sp_dense2)
SHAPED(xdot_of_three, 2, 1, (i == 0 ? sp_dense2 : sp_dense1), sp_dense3)
