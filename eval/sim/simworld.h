/* The scalar wall helpers of catchme.eval.sim.world in C, shared by the
 * compiled flight loop (flightloop.c) and the people's steps (peoplestep.c),
 * operation for operation as the Python computes them. The sources that
 * include it are keyed on its text as well (catchme.eval.sim.native.digest,
 * the harness's row keys). */
#ifndef CATCHME_SIMWORLD_H
#define CATCHME_SIMWORLD_H

#include <math.h>

/* world.nearest_distance over segments (x0, y0, x1, y1). */
static double nearest(double x, double y, const double *seg, int n) {
    double best = INFINITY;
    for (int i = 0; i < n; i++) {
        const double *q = seg + 4 * i;
        double ex = q[2] - q[0], ey = q[3] - q[1];
        double wx = x - q[0], wy = y - q[1];
        double ee = ex * ex + ey * ey;
        double s = ee > 1e-12 ? (wx * ex + wy * ey) / ee : 0.0;
        s = s < 0.0 ? 0.0 : (s > 1.0 ? 1.0 : s);
        double dx = wx - s * ex, dy = wy - s * ey;
        double d = dx * dx + dy * dy;
        if (d < best) best = d;
    }
    return sqrt(best);
}

#endif
