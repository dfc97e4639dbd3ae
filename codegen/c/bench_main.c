/* Test image: solves the embedded instances, prints each result and its
 * SysTick count, checks against the expected results and exits with the
 * number of mismatches (0: all agree).
 *
 * Stack: before each call the PAINT_WORDS words below the caller's stack
 * pointer are painted; after it the lowest word changed gives the call's
 * real peak (every frame of the entry point, library calls included). Calls
 * during which SysTick wrapped are left out (its exception frame would
 * count). Printed at the end as "s TAG PEAK_BYTES CALLS" per tag. */
#include "instances.h"
#include "semihost.h"
#include "bench_util.h"

int solver_solve(const float *q, const float *l, const float *u, float *x);
int solver_solve_params(const float *p, float *x);
void solver_reset(void);

#define SYST_CSR (*(volatile unsigned int *)0xE000E010)
#define SYST_RVR (*(volatile unsigned int *)0xE000E014)

static char line[32 + 9 * INST_N];
static float x[INST_N];

static unsigned int stack_peak[2], stack_calls[2];

static inline __attribute__((always_inline)) void measure(int k, unsigned int wraps0) {
  unsigned int used = stack_used();
  if (wraps0 != systick_wraps) return;
  if (used > stack_peak[k]) stack_peak[k] = used;
  ++stack_calls[k];
}

static int report(const char *tag, int i, int status, unsigned long long ticks, const float *expect, float tol) {
  char *p = line;
  int j, bad = 0;
  union { float f; unsigned int u; } b;
  *p++ = tag[0]; *p++ = ' ';
  p = put_uint(p, (unsigned long long)i); *p++ = ' ';
  p = put_uint(p, (unsigned long long)status); *p++ = ' ';
  p = put_uint(p, ticks);
  for (j = 0; j < INST_N; ++j) {
    float d = x[j] - expect[j], a = expect[j] < 0.0f ? -expect[j] : expect[j];
    b.f = x[j];
    *p++ = ' ';
    p = put_hex(p, b.u);
    if (!(d <= tol * (1.0f + a) && -d <= tol * (1.0f + a))) bad = 1;
  }
  *p++ = '\n'; *p = 0;
  sh_write0(line);
  return bad;
}

static void report_stack(const char *tag, int k) {
  char *p = line;
  *p++ = 's'; *p++ = ' '; *p++ = tag[0]; *p++ = ' ';
  p = put_uint(p, stack_peak[k]); *p++ = ' ';
  p = put_uint(p, stack_calls[k]);
  *p++ = '\n'; *p = 0;
  sh_write0(line);
}

int main(void) {
  int i, bad = 0;
  SYST_RVR = 0xFFFFFFu;
  SYST_CVR = 0u;
  SYST_CSR = 7u; /* processor clock, interrupt on wrap, enabled */
  for (i = 0; i < INST_COUNT; ++i) {
    unsigned long long t0, t1;
    unsigned int w0;
    int st;
    paint();
    w0 = systick_wraps;
    t0 = ticks_now();
    st = solver_solve(inst_q[i], inst_l[i], inst_u[i], x);
    t1 = ticks_now();
    measure(0, w0);
    bad += report("r", i, st, t1 - t0, expect_x[i], inst_tol[i]);
  }
#if INST_PCOUNT > 0
  solver_reset();
  for (i = 0; i < INST_PCOUNT; ++i) {
    unsigned long long t0, t1;
    unsigned int w0;
    int st;
    paint();
    w0 = systick_wraps;
    t0 = ticks_now();
    st = solver_solve_params(inst_p[i], x);
    t1 = ticks_now();
    measure(1, w0);
    bad += report("p", i, st, t1 - t0, expect_px[i], inst_ptol[i]);
  }
#endif
  report_stack("r", 0);
  report_stack("p", 1);
  sh_write0(bad ? "done mismatch\n" : "done ok\n");
  return bad;
}
