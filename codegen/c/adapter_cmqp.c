/* The test image's solver calls, for cmqp. */
#include "cmqp.h"

int solver_solve(const float *q, const float *l, const float *u, float *x);
int solver_solve_params(const float *p, float *x);
void solver_reset(void);

int solver_solve(const float *q, const float *l, const float *u, float *x) { return cmqp_solve(q, l, u, x); }
int solver_solve_params(const float *p, float *x) { return cmqp_solve_params(p, x); }
void solver_reset(void) { cmqp_reset(); }
