/* Test image for the safety layer's worst case (codegen/safety_bench.py):
 * for each case of safety_cases.h, fill the memory with 14 frames (more than
 * the memory keeps) of points at case_d m in every segment while the drone
 * turns by case_turn rad a frame (CASE_PERIOD s apart), then ask for the safe command with every
 * segment blind now (every remembered point in reach is projected on), a
 * velocity of case_v and a command of case_u m/s; print the SysTick ticks of
 * the slowest update, of the command and of the QP's bounds
 * (catchme_safety_qp_bounds, the command as the expected one, at the
 * BOUNDS_* arguments the MPC step passes). */
#include <math.h>
#include "catchme_safety.h"
#include "semihost.h"
#include "bench_util.h"
#include "safety_cases.h"

#define SYST_CSR (*(volatile unsigned int *)0xE000E010)
#define SYST_RVR (*(volatile unsigned int *)0xE000E014)
static catchme_safety_memory_t mem;
static char line[64];

static void report(char tag, unsigned long long t) {
  char *p = line;
  *p++ = tag; *p++ = ' ';
  p = put_uint(p, t); *p++ = '\n'; *p = 0;
  sh_write0(line);
}

int main(void) {
  float seen[CATCHME_SAFETY_SEGMENTS], blind[CATCHME_SAFETY_SEGMENTS], out[3];
  int c, k, j;
  (void)put_hex; (void)paint; (void)stack_used;
  SYST_RVR = 0xFFFFFFu; SYST_CVR = 0u; SYST_CSR = 7u;
  for (j = 0; j < CATCHME_SAFETY_SEGMENTS; j++) blind[j] = NAN;
  for (c = 0; c < NCASE; c++) {
    unsigned long long t0, t1, worst = 0;
    float v[2], cmd[3];
    catchme_safety_reset(&mem);
    for (k = 0; k < 14; k++) {
      for (j = 0; j < CATCHME_SAFETY_SEGMENTS; j++) seen[j] = case_d[c] + 0.05f * (float)((j + k) % 4);
      t0 = ticks_now();
      catchme_safety_update(&safety_cfg, &mem, seen, case_turn[c] * (float)k, 0.0f, 0.0f, CASE_PERIOD);
      t1 = ticks_now();
      if (t1 - t0 > worst) worst = t1 - t0;
    }
    report('u', worst);
    v[0] = case_v[c]; v[1] = 0.3f * case_v[c];
    cmd[0] = case_u[c]; cmd[1] = -0.4f * case_u[c]; cmd[2] = 1.0f;
    t0 = ticks_now();
    catchme_safety_command(&safety_cfg, &mem, blind, case_turn[c] * 14.0f, v, cmd, out);
    t1 = ticks_now();
    report('c', t1 - t0);
#if CATCHME_SAFETY_QP_BOUNDS
    {
      float c_row[CATCHME_SAFETY_SEGMENTS], yaw_lim;
      t0 = ticks_now();
      catchme_safety_qp_bounds(&safety_cfg, &mem, blind, case_turn[c] * 14.0f, v, cmd, case_u[c], BOUNDS_TIGHTEN,
                               BOUNDS_CAP, BOUNDS_NEAR, BOUNDS_NEAR_SPEED, c_row, &yaw_lim);
      t1 = ticks_now();
      report('b', t1 - t0);
    }
#endif
  }
  sh_write0("done ok\n");
  return 0;
}
