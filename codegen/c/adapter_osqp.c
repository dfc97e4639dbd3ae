/* The test image's solver calls, for OSQP's generated code (vectors mode). */
#include "osqp.h"
#include "workspace.h"

int solver_solve(const float *q, const float *l, const float *u, float *x);
int solver_solve_params(const float *p, float *x);
void solver_reset(void);

int solver_solve(const float *q, const float *l, const float *u, float *x) {
  int i; /* INST_N: the QP size, from instances.h */
  const int n = OSQP_N;
  osqp_update_data_vec(&solver, q, l, u);
  osqp_solve(&solver);
  for (i = 0; i < n; ++i) x[i] = solver.solution->x[i];
  return (int)solver.info->status_val;
}
int solver_solve_params(const float *p, float *x) { (void)p; (void)x; return -1; }
void solver_reset(void) {}
