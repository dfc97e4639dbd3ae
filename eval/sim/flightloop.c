/* The flight model's physics steps between two frames, in C.
 *
 * catchme.eval.sim.flight.step, flight.drift_step and the runner's wall and
 * watchdog tests (world.nearest_distance, flight.motors_stopped), operation
 * for operation as the Python computes them, for a run of physics steps under
 * one held command: the command changes only when a frame reaches the policy,
 * so the runner calls fl_run once per stretch between two such moments and
 * steps the people (Python) along the poses it returns.
 *
 * Built by catchme.eval.sim.native with -ffp-contract=off (no fused
 * multiply-add) and -fno-builtin (cos, sin and tan are libm's calls, the ones
 * Python's math module makes). Python's min(a, b) and max(a, b) return their
 * first argument unless the second is strictly smaller (larger): PYMIN and
 * PYMAX keep that, signed zeros included.
 */
#include <math.h>
#include <stdint.h>

#include "simworld.h" /* nearest: world.nearest_distance */

#define PYMIN(a, b) ((b) < (a) ? (b) : (a))
#define PYMAX(a, b) ((b) > (a) ? (b) : (a))

/* State: x y z vx vy tx ty ix iy yaw yaw_rate yaw_sp age (flight.FlightState's order). */
enum { SX, SY, SZ, SVX, SVY, STX, STY, SIX, SIY, SYAW, SRATE, SYSP, SAGE, NSTATE };

/* Parameters, worked out in Python as flight.step works them out. */
typedef struct {
    double dt, watchdog_level, watchdog_stop, ilim, kp, ki, tilt_max, deg_to_rad, k_att, g, drag,
        tau_yaw, yaw_rate_max, dr, drift_a, drift_q, drone_radius;
    int32_t drifting, n_walls;
    /* The run's arrays: the state (in/out), the drift (in/out), the drift's
     * normals (two a step), the walls (x0 y0 x1 y1), and per step the pose
     * (x y z yaw tx ty), the true velocity (the loop's plus the drift) and
     * the flags (1: within the drone's radius of a wall, 2: motors stopped
     * by the watchdog). */
    double *st, *bxy;
    const double *xi, *walls;
    double *pose, *vel;
    uint8_t *flags;
} fl_params;

int fl_version(void) { return 2; }

/* Fly steps k0 .. k0 + n_steps - 1 from the state (updated in place) under
 * the body-frame command (c0, c1, c2) = (vx, vy, yaw_rate), fresh for the
 * first step only; the steps' rows of pose, vel and flags are written. */
void fl_run(const fl_params *p, int32_t k0, int32_t n_steps, int32_t fresh, double c0, double c1, double c2) {
    const double dt = p->dt;
    const double cmd[3] = {c0, c1, c2};
    double *st = p->st, *bxy = p->bxy;
    const double *xi = p->drifting ? p->xi + 2 * (long)k0 : 0, *walls = p->walls;
    double *pose = p->pose + 6 * (long)k0, *vel = p->vel + 2 * (long)k0;
    uint8_t *flags = p->flags + k0;
    double x = st[SX], y = st[SY], z = st[SZ], vx = st[SVX], vy = st[SVY], tx = st[STX], ty = st[STY];
    double ix = st[SIX], iy = st[SIY], yaw = st[SYAW], yrate = st[SRATE], ysp = st[SYSP], age = st[SAGE];
    double bx = bxy[0], by = bxy[1];
    for (int k = 0; k < n_steps; k++) {
        double nage = (fresh && k == 0) ? 0.0 : age + dt;
        double cx, cy, nix, niy, nysp;
        if (nage >= p->watchdog_level) {
            cx = cy = 0.0;
            nix = niy = 0.0;
            nysp = yaw;
        } else {
            double c = cos(yaw), sn = sin(yaw);
            double ex = c * cmd[0] - sn * cmd[1] - vx;
            double ey = sn * cmd[0] + c * cmd[1] - vy;
            double ilim = p->ilim;
            nix = PYMIN(PYMAX(ix + ex * dt, -ilim), ilim);
            niy = PYMIN(PYMAX(iy + ey * dt, -ilim), ilim);
            double lim = p->tilt_max;
            cx = PYMIN(PYMAX(p->kp * ex + p->ki * nix, -lim), lim) * p->deg_to_rad;
            cy = PYMIN(PYMAX(p->kp * ey + p->ki * niy, -lim), lim) * p->deg_to_rad;
            nysp = ysp + cmd[2] * dt;
        }
        double ntx = tx + p->k_att * (cx - tx), nty = ty + p->k_att * (cy - ty);
        double ax = p->g * tan(ntx) - p->drag * vx;
        double ay = p->g * tan(nty) - p->drag * vy;
        double nvx = vx + ax * dt, nvy = vy + ay * dt;
        double nx = x + nvx * dt, ny = y + nvy * dt;
        double want = (nysp - yaw) / p->tau_yaw;
        want = PYMIN(PYMAX(want, -p->yaw_rate_max), p->yaw_rate_max);
        double rate = PYMIN(PYMAX(want, yrate - p->dr), yrate + p->dr);
        double nyaw = yaw + rate * dt;
        x = nx; y = ny; vx = nvx; vy = nvy; tx = ntx; ty = nty; ix = nix; iy = niy;
        yaw = nyaw; yrate = rate; ysp = nysp; age = nage;
        double ovx = vx, ovy = vy;
        if (p->drifting) {
            bx = p->drift_a * bx + p->drift_q * xi[2 * k];
            by = p->drift_a * by + p->drift_q * xi[2 * k + 1];
            x = x + bx * dt;
            y = y + by * dt;
            ovx = vx + bx;
            ovy = vy + by;
        }
        double *o = pose + 6 * k;
        o[0] = x; o[1] = y; o[2] = z; o[3] = yaw; o[4] = tx; o[5] = ty;
        vel[2 * k] = ovx;
        vel[2 * k + 1] = ovy;
        uint8_t f = 0;
        if (p->n_walls > 0 && nearest(x, y, walls, p->n_walls) < p->drone_radius) f |= 1;
        if (age >= p->watchdog_stop) f |= 2;
        flags[k] = f;
    }
    st[SX] = x; st[SY] = y; st[SZ] = z; st[SVX] = vx; st[SVY] = vy; st[STX] = tx; st[STY] = ty;
    st[SIX] = ix; st[SIY] = iy; st[SYAW] = yaw; st[SRATE] = yrate; st[SYSP] = ysp; st[SAGE] = age;
    bxy[0] = bx;
    bxy[1] = by;
}
