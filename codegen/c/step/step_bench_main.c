/* Test image for the whole step: replays the embedded frame sequences
 * (step_inputs.h, written by codegen/step_bench.py) through catchme_step,
 * prints each command (float bits in hex), its status and SysTick count, and
 * exits with the number of commands that differ bit for bit from the host
 * build's. Stack: the window below the stack pointer is painted before each
 * step; the lowest word changed gives the step's peak (steps during which
 * SysTick wrapped are left out: its exception frame would count). */
#include "catchme_step.h"
#define PAINT_WORDS 2048u
#include "semihost.h"
#include "bench_util.h"
#include "step_inputs.h"

#define SYST_CSR (*(volatile unsigned int *)0xE000E010)
#define SYST_RVR (*(volatile unsigned int *)0xE000E014)
static char line[96];
static unsigned int peak, measured;

static inline __attribute__((always_inline)) void measure(unsigned int wraps0) {
  unsigned int used = stack_used();
  if (wraps0 != systick_wraps) return;
  if (used > peak) peak = used;
  ++measured;
}

static unsigned int bits(float f) {
  union { float f; unsigned int u; } b;
  b.f = f;
  return b.u;
}

int main(void) {
  int i, bad = 0;
  SYST_RVR = 0xFFFFFFu;
  SYST_CVR = 0u;
  SYST_CSR = 7u;
  for (i = 0; i < IN_COUNT; ++i) {
    unsigned long long t0, t1;
    unsigned int w0, out[3];
    catchme_cmd_t c;
    char *p = line;
    int j, mis = 0;
    if (in_reset[i]) catchme_reset();
    paint();
    w0 = systick_wraps;
    t0 = ticks_now();
    c = catchme_step(in_null[i] ? 0 : in_frames[i], in_yaw[i], in_t[i]);
    t1 = ticks_now();
    measure(w0);
    out[0] = bits(c.vx); out[1] = bits(c.vy); out[2] = bits(c.yaw_rate);
    *p++ = 'c'; *p++ = ' ';
    p = put_uint(p, (unsigned long long)i); *p++ = ' ';
    p = put_uint(p, c.status); *p++ = ' ';
    p = put_uint(p, t1 - t0);
    for (j = 0; j < 3; ++j) {
      *p++ = ' ';
      p = put_hex(p, out[j]);
      if (out[j] != expect_bits[i][j]) mis = 1;
    }
    if (c.status != expect_status[i]) mis = 1;
    bad += mis;
    *p++ = '\n'; *p = 0;
    sh_write0(line);
  }
  {
    char *p = line;
    *p++ = 's'; *p++ = ' ';
    p = put_uint(p, peak); *p++ = ' ';
    p = put_uint(p, measured);
    *p++ = '\n'; *p = 0;
    sh_write0(line);
  }
  sh_write0(bad ? "done mismatch\n" : "done ok\n");
  return bad;
}
