/* The test image's solver calls, stubbed: the baseline image whose flash and
 * RAM are subtracted from a solver's image to give the solver's own. */
int solver_solve(const float *q, const float *l, const float *u, float *x);
int solver_solve_params(const float *p, float *x);
void solver_reset(void);

int solver_solve(const float *q, const float *l, const float *u, float *x) { (void)q; (void)l; (void)u; (void)x; return 0; }
int solver_solve_params(const float *p, float *x) { (void)p; (void)x; return 0; }
void solver_reset(void) {}
