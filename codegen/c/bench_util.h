/* Helpers shared by the QEMU bench images (never used by the solver or the
 * step): SysTick time, stack painting, decimal/hex output without printf.
 * Include after semihost.h; define PAINT_WORDS first for another window. */
#ifndef BENCH_UTIL_H
#define BENCH_UTIL_H
#include "semihost.h"

#define SYST_CVR (*(volatile unsigned int *)0xE000E018)
#define PAINT 0xC5A3E17Bu
#ifndef PAINT_WORDS
#define PAINT_WORDS 4096u /* 16 KB: a peak this large is reported as such (window full) */
#endif
#define PAINT_GAP 16u /* words left unpainted just below the stack pointer */

static unsigned int *paint_lo, *paint_hi;

/* Paint the window below the current stack pointer (called from main only:
 * inlined, so no frame of its own lies in the window). */
static inline __attribute__((always_inline)) void paint(void) {
  __UINTPTR_TYPE__ sp, lo = (__UINTPTR_TYPE__)&_ebss;
  unsigned int *p;
  __asm volatile("mov %0, sp" : "=r"(sp));
  sp -= 4u * PAINT_GAP;
  paint_hi = (unsigned int *)sp;
  paint_lo = (unsigned int *)(sp - lo > 4u * PAINT_WORDS ? sp - 4u * PAINT_WORDS : lo);
  for (p = paint_lo; p < paint_hi; ++p) *(volatile unsigned int *)p = PAINT;
}

/* Bytes from the stack pointer at the call down to the lowest changed word. */
static inline __attribute__((always_inline)) unsigned int stack_used(void) {
  unsigned int *p = paint_lo;
  while (p < paint_hi && *(volatile unsigned int *)p == PAINT) ++p;
  return (unsigned int)((char *)(paint_hi + PAINT_GAP) - (char *)p);
}

static unsigned long long ticks_now(void) { /* down-counter plus wraps, race-free */
  unsigned int w, c;
  do { w = systick_wraps; c = SYST_CVR; } while (w != systick_wraps);
  return ((unsigned long long)w << 24) + (0xFFFFFFu - c);
}

static char *put_uint(char *p, unsigned long long v) {
  char tmp[24];
  int k = 0;
  do { tmp[k++] = (char)('0' + (int)(v % 10u)); v /= 10u; } while (v);
  while (k) *p++ = tmp[--k];
  return p;
}

static char *put_hex(char *p, unsigned int v) {
  int k;
  for (k = 28; k >= 0; k -= 4) *p++ = "0123456789abcdef"[(v >> k) & 0xFu];
  return p;
}
#endif
