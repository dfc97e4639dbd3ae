/* Minimal Cortex-M4F startup: vector table, FPU on, .data/.bss, semihosting. */
#include "semihost.h"

extern unsigned int _sidata, _sdata, _edata, _sbss, _ebss, _estack;
int main(void);
void Reset_Handler(void); /* global: the linker script's entry point */
volatile unsigned int systick_wraps;

#define CPACR (*(volatile unsigned int *)0xE000ED88)

void Reset_Handler(void) {
  unsigned int *src = &_sidata, *dst = &_sdata;
  CPACR |= 0xFu << 20; /* CP10, CP11 full access: before any float instruction */
  __asm volatile("dsb\n\tisb");
  while (dst < &_edata) *dst++ = *src++;
  for (dst = &_sbss; dst < &_ebss;) *dst++ = 0;
  sh_exit(main());
}

static void Fault_Handler(void) {
  sh_write0("fault\n");
  sh_exit(99);
}

static void SysTick_Handler(void) { ++systick_wraps; }

__attribute__((section(".isr_vector"), used)) static void (*const vectors[16])(void) = {
    (void (*)(void))(&_estack), Reset_Handler, Fault_Handler, Fault_Handler, Fault_Handler,
    Fault_Handler, Fault_Handler, 0, 0, 0, 0, Fault_Handler, Fault_Handler, 0, Fault_Handler,
    SysTick_Handler};

/* Semihosting: bkpt 0xAB with the operation in r0 and its argument in r1. */
static int sh_call(int op, const void *arg) {
  register int r0 __asm("r0") = op;
  register const void *r1 __asm("r1") = arg;
  __asm volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
  return r0;
}

void sh_write0(const char *s) { sh_call(0x04, s); }

void sh_exit(int status) {
  unsigned int block[2] = {0x20026u, (unsigned int)status}; /* ADP_Stopped_ApplicationExit */
  sh_call(0x20, block);                                     /* SYS_EXIT_EXTENDED */
  for (;;) {
  }
}
