/* cmqp: the iteration loop, sanitising and scaling around the generated code. */
#include "cmqp.h"
#include "cmqp_gen.h"

#define CMQP_INF 1e30f         /* infinity of the scaled bounds, finite in float */
#define CMQP_INF_THRESH 1e20f  /* |bound| >= this is infinite */
#define CMQP_FLT_MAX 3.402823466e38f

/* Warm-start state, scaled: two buffers of (x, z, w), w = y / rho per row, used in turn. */
static float ws[2][CMQP_N + 2 * CMQP_M];
static int cur;
static int n_iters = CMQP_ITERS;
static int last_iters;
static float tol = CMQP_TOL;
static float qs[CMQP_N], ls[CMQP_M], us[CMQP_M];
static float qlu[CMQP_N + 2 * CMQP_M]; /* pack's output */
static float last_viol, last_dual;
static int stale; /* the last call's iterates do not warm-start a valid QP: start cold */
static float p_prev[CMQP_NP > 0 ? CMQP_NP : 1]; /* cmqp_solve_params' last parameter vector (after clamping) */
static int have_prev;
static const float *arg[CMQP_SZ_ARG];
static float *res[CMQP_SZ_RES];
static int iw[CMQP_SZ_IW + 1];
static float w[CMQP_SZ_W + 1];

static int cmqp_finite(float v) { return (v < 0.0f ? -v : v) <= CMQP_FLT_MAX; } /* false for NaN */
static float clampf(float v, float lo, float hi) { return v < lo ? lo : (v > hi ? hi : v); }

void cmqp_reset(void) {
  __builtin_memset(ws, 0, sizeof ws); /* both buffers: +0.0f is all-zero bits */
  cur = 0;
  stale = 0;
  have_prev = 0;
}

/* The loop's bound by construction: never more than CMQP_MAX_ITERS (cmqp.h). */
void cmqp_set_iters(int iters) { n_iters = iters < 1 ? 1 : (iters > CMQP_MAX_ITERS ? CMQP_MAX_ITERS : iters); }

void cmqp_set_tol(float t) { tol = t > 0.0f ? t : 0.0f; } /* NaN -> 0: off */

int cmqp_last_iters(void) { return last_iters; }

/* Termination test between two consecutive iterates (scaled): the change of
 * w = y / rho (the primal residual of the relaxed step) and rho times the
 * change of z (a bound on the dual residual's terms), both at most tol. */
static int converged(const float *s1, const float *s0) {
  int i;
  for (i = 0; i < CMQP_M; ++i) {
    float dz = s1[CMQP_N + i] - s0[CMQP_N + i], dw = s1[CMQP_N + CMQP_M + i] - s0[CMQP_N + CMQP_M + i];
    dz = (dz < 0.0f ? -dz : dz) * cmqp_rho[i];
    dw = dw < 0.0f ? -dw : dw;
    if (!(dz <= tol && dw <= tol)) return 0;
  }
  return 1;
}

float cmqp_last_violation(void) { return last_viol; }

float cmqp_last_dual_residual(void) { return last_dual; }

/* |v|: one vabs on the M4F (a compare and a select otherwise); only compared
 * or summed here, where -0 and +0 act alike. */
static float absf(float v) { return __builtin_fabsf(v); }

/* One bound: NaN -> dropped, +-1e20 and beyond -> infinite, then clamped to
 * its documented range [lo, hi] (+-CMQP_INF where it may be infinite). */
static float bound(float v, float inf, float lo, float hi, int *status) {
  if (v != v) { *status |= CMQP_INPUT_FIXED; return inf; }
  if (v <= -CMQP_INF_THRESH) v = -CMQP_INF;
  else if (v >= CMQP_INF_THRESH) v = CMQP_INF;
  if (v < lo || v > hi) { *status |= CMQP_INPUT_FIXED; v = clampf(v, lo, hi); }
  return v;
}

/* Bound on |P x + q + A'y| (original units) at the last iterate s1, from the
 * last step s0 -> s1 (see codegen/safety.py for the algebra). */
static float dual_residual(const float *s1, const float *s0) {
  int i;
  float wmax = 0.0f, dxmax = 0.0f, r = 0.0f;
  for (i = 0; i < CMQP_M; ++i) {
    float w = cmqp_rho[i] * ((s0[CMQP_N + i] - s1[CMQP_N + i])
                             + (CMQP_ALPHA - 1.0f) * (s1[CMQP_N + CMQP_M + i] - s0[CMQP_N + CMQP_M + i]));
    w = absf(w);
    if (w > wmax) wmax = w;
  }
  for (i = 0; i < CMQP_N; ++i) {
    float d = absf(s1[i] - s0[i]);
    if (d > dxmax) dxmax = d;
  }
  for (i = 0; i < CMQP_N; ++i) {
    float v = cmqp_rd_g[i] * (CMQP_SIGMA * absf(s1[i] - s0[i]) + cmqp_rd_a[i] * wmax
                              + (CMQP_ALPHA - 1.0f) * cmqp_rd_p[i] * dxmax);
    if (v > r) r = v;
  }
  return r;
}

/* Largest row violation of the scaled xs (original units), kept as last_viol. */
static float violation(const float *xs) {
  arg[0] = xs; arg[1] = ls; arg[2] = us; res[0] = &last_viol;
  cmqp_viol(arg, res, iw, w, 0);
  return last_viol;
}

int cmqp_solve(const float *q, const float *l, const float *u, float *x) {
  int i, k, implausible, box_out, status = CMQP_OK;
  float *s;
  for (i = 0; i < CMQP_N; ++i) {
    float v = q[i];
    if (!cmqp_finite(v)) { status |= CMQP_INPUT_FIXED; v = 0.0f; }
    if (v < cmqp_q_lo[i] || v > cmqp_q_hi[i]) {
      status |= CMQP_INPUT_FIXED;
      v = clampf(v, cmqp_q_lo[i], cmqp_q_hi[i]);
    }
    qs[i] = cmqp_qscale[i] * v;
  }
  for (i = 0; i < CMQP_M; ++i) {
    float lo = bound(l[i], -CMQP_INF, cmqp_l_lo[i], cmqp_l_hi[i], &status);
    float hi = bound(u[i], CMQP_INF, cmqp_u_lo[i], cmqp_u_hi[i], &status);
    if (lo >= CMQP_INF) { status |= CMQP_INPUT_FIXED; lo = -CMQP_INF; } /* l = +inf: dropped */
    if (hi <= -CMQP_INF) { status |= CMQP_INPUT_FIXED; hi = CMQP_INF; } /* u = -inf: dropped */
    if (lo > hi) { status |= CMQP_BOUNDS_CROSSED; lo = hi = 0.5f * lo + 0.5f * hi; }
    ls[i] = lo <= -CMQP_INF ? -CMQP_INF : cmqp_rowscale[i] * lo;
    us[i] = hi >= CMQP_INF ? CMQP_INF : cmqp_rowscale[i] * hi;
  }
  /* A warm start from a flagged call, or one that has blown up, could take
   * many calls to unwind: start cold instead. */
  if (stale) { cmqp_reset(); status |= CMQP_COLD_START; }
  arg[3] = qs; arg[4] = ls; arg[5] = us;
  for (k = 0; k < n_iters; ++k) {
    arg[0] = ws[cur]; arg[1] = ws[cur] + CMQP_N; arg[2] = ws[cur] + CMQP_N + CMQP_M;
    res[0] = ws[cur ^ 1]; res[1] = ws[cur ^ 1] + CMQP_N; res[2] = ws[cur ^ 1] + CMQP_N + CMQP_M;
    cmqp_iter(arg, res, iw, w, 0);
    cur ^= 1;
    if (tol > 0.0f && (k + 1) % CMQP_CHECK_EVERY == 0 && k + 1 < n_iters && converged(ws[cur], ws[cur ^ 1])) {
      ++k;
      break;
    }
  }
  last_iters = k;
  s = ws[cur];
  implausible = 0;
  for (i = 0; i < CMQP_N + 2 * CMQP_M; ++i) {  /* blown up (or NaN): reset; beyond the limits: next call cold */
    float a = absf(s[i]);
    if (a <= cmqp_ws_max[i]) continue; /* cmqp_ws_max < CMQP_INF: the usual case, one test */
    if (!(a <= CMQP_INF)) break;
    implausible = 1;
  }
  if (i < CMQP_N + 2 * CMQP_M) { status |= CMQP_RESET; cmqp_reset(); s = ws[cur]; }
  last_dual = dual_residual(s, ws[cur ^ 1]);
  if (!(last_dual <= CMQP_DUAL_TOL)) status |= CMQP_NOT_OPTIMAL;
  __builtin_memcpy(qs, s, sizeof qs); /* the answer, scaled, in qs (free by now) */
  box_out = 0;
  for (k = 0; k < CMQP_NBOX; ++k) {   /* rows a x_j in [l, u]: clamp x_j; how far it was out (row units) */
    int r = cmqp_box_row[k], j = cmqp_box_var[k];
    float a = cmqp_box_scale[k], lo = a * ls[r], hi = a * us[r], c;
    if (a < 0.0f) { float t = lo; lo = hi; hi = t; }
    c = clampf(qs[j], lo, hi);
    /* |x_j - c| |A_rj| above CMQP_STALE_VIOL (a is 1 / (E_r A_rj D_j)) */
    if (absf(c - qs[j]) > CMQP_STALE_VIOL * absf(cmqp_rowscale[r] * a)) box_out = 1;
    qs[j] = c;
  }
  for (i = 0; i < CMQP_N; ++i) {  /* unscaled; hard limits: the box rows' hull, whatever the inputs */
    x[i] = cmqp_xscale[i] * qs[i];
    if (!cmqp_finite(x[i])) { x[i] = 0.0f; status |= CMQP_RESET; }
    x[i] = clampf(x[i], cmqp_xlo[i], cmqp_xhi[i]);
  }
  /* NOT_CONVERGED is the answer's: a row of x clamped to its box rows
   * violated (the hard limits, their hull, change nothing on a valid QP).
   * The cold restart also counts how far the last iterate was outside its
   * box rows, which the answer's violation no longer shows. */
  if (!(violation(qs) <= CMQP_VIOL_TOL)) status |= CMQP_NOT_CONVERGED;
  stale = (status & CMQP_STALE_AFTER) != 0 || !(last_viol <= CMQP_STALE_VIOL) || box_out || implausible;
  return status;
}

int cmqp_solve_params(const float *p, float *x) {
  static float ps[CMQP_NP > 0 ? CMQP_NP : 1];
  int i, status = CMQP_OK;
  float jump = 0.0f;
  for (i = 0; i < CMQP_NP; ++i) {
    float v = p[i];
    if (v != v) { status |= CMQP_INPUT_FIXED; v = cmqp_p_nominal[i]; }
    if (v < cmqp_p_lo[i] || v > cmqp_p_hi[i]) { status |= CMQP_INPUT_FIXED; v = clampf(v, cmqp_p_lo[i], cmqp_p_hi[i]); }
    ps[i] = v;
    jump += absf(v - p_prev[i]) * cmqp_p_width_inv[i]; /* the move from the last call, in range widths */
    p_prev[i] = v;
  }
  /* A warm start from a QP far from this one lags (CMQP_JUMP_MAX): start cold. */
  if (have_prev && !(jump <= CMQP_JUMP_MAX * (float)CMQP_NP)) stale = 1;
  arg[0] = ps; res[0] = qlu; res[1] = qlu + CMQP_N; res[2] = qlu + CMQP_N + CMQP_M;
  cmqp_pack(arg, res, iw, w, 0);
  status |= cmqp_solve(qlu, qlu + CMQP_N, qlu + CMQP_N + CMQP_M, x);
  if (status & CMQP_STALE_AFTER) stale = 1; /* a clamped parameter counts as a flagged call */
  have_prev = 1; /* after the solve: its cold start (cmqp_reset) clears it */
  return status;
}
