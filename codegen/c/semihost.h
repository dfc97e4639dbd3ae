/* Semihosting for the test images (never used by the solver). */
#ifndef SEMIHOST_H
#define SEMIHOST_H
void sh_write0(const char *s);
void sh_exit(int status) __attribute__((noreturn));
extern volatile unsigned int systick_wraps;
extern unsigned int _ebss; /* end of .bss: the stack may grow down to it */
#endif
