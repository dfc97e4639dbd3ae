/* The shipped people's steps between two frames, in C.
 *
 * catchme.eval.sim.people.Person.step, Person._respect_walls, Person.parts
 * (body.parts, body.gait_phase), Chaser.desired, Approach.desired (and
 * people._free_ahead), Circle.desired and Circle.step, and the runner's
 * separation, catch and crash tests, operation for operation as the Python
 * computes them, for the people of a run that are all of these classes (the
 * classes themselves, not subclasses; catchme.eval.sim.people_native says
 * which mixes): the runner calls pp_run once per stretch of
 * physics steps that flightloop.c flew, and pp_parts for the capture at a
 * stretch's first step.
 *
 * Built by catchme.eval.sim.native with flightloop.c's flags:
 * -ffp-contract=off (no fused multiply-add) and -fno-builtin (cos, sin,
 * atan2, sqrt, fmod are libm's calls, the ones Python's math module and
 * float type make). Python's own arithmetic, copied here: the float modulo
 * (CPython's float_rem, PYMOD), min and max (PYMIN, PYMAX: the first
 * argument unless the second is strictly smaller or larger), and
 * math.hypot, which is not libm's hypot but CPython's vector_norm (py_hypot;
 * the runner checks it against this interpreter's math.hypot before it uses
 * the library, catchme.eval.sim.native.people_library). A chaser's random
 * draws (rng.uniform) and the planner's waypoints stay Python: callbacks. A
 * circler's draws (its reversal intervals' exponentials, its radius
 * wander's normals) follow the clock alone: Python draws them before the
 * run, in the order the Python steps would, and the C takes them in turn.
 */
#include <float.h>
#include <math.h>
#include <stdint.h>

#include "simworld.h" /* nearest: world.nearest_distance */

#define PYMIN(a, b) ((b) < (a) ? (b) : (a))
#define PYMAX(a, b) ((b) > (a) ? (b) : (a))

static const double PI = 3.141592653589793, TWO_PI = 6.283185307179586, HALF_PI = 1.5707963267948966;

enum { CHASER, APPROACH, CIRCLE };

/* A person (Person's kinematics, PersonParams, BodyParams, and its kind's
 * state: a chaser's, with its history of the drone as seen in a ring of
 * h_cap entries; a walker's; a circler's, with its draws). */

typedef struct {
    double x, y, heading, speed;
    double gait_x, gait_y, gait_phase;          /* Person._gait */
    double clear_x, clear_y, clear;             /* Person._clear */
    double radius, height, accel, turn_rate, reaction;
    double torso_radius, hip, knee, leg_radius, leg_apart, arm_radius, arm_apart, arm_low, shoulder,
        arm_swing, step_length;
    double mean, peak, period, t_start, next_draw, v, wp_x, wp_y, replan_at, commit_distance, standoff,
        commit_heading, commit_until, reach_lo, reach_hi, reach, approach, capture;
    /* Approach (v: its speed; t_start) */
    double target_x, target_y, dir, ramp_time, brake, stop_offset, aim_until;
    /* Circle (v: its speed) */
    double cx, cy, circle_r, sense, mean_rev, next_rev, wander_sd, tau, r_aim, t_aim;
    int32_t kind, walker, has_wp, approaching, passes, circles, has_planner, h_cap, h_head, h_len;
    int32_t through, follow, n_exp, i_exp, n_norm, i_norm;
    double *ht, *hx, *hy;
    const double *exps, *norms; /* a circler's draws, in turn */
} pp_person;

/* Draws and waypoints from Python (the run's generator, the shared planner):
 * uniform(i, lo, hi) is person i's rng.uniform(lo, hi); waypoint(i, x, y, gx, gy, out)
 * writes person i's planner.waypoint((x, y), (gx, gy)) and returns 1, or 0
 * for None. */
typedef double (*pp_uniform)(int32_t i, double lo, double hi);
typedef int32_t (*pp_waypoint)(int32_t i, double x, double y, double gx, double gy, double *out);

typedef struct {
    double dt, min_sep, crash_x, crash_y;
    int32_t n_people, n_walls, n_parts, stop_on_crash;
    int32_t outcome, crashed, crash_step, error; /* outcome: 0 survived, 1 caught, 2 crash_wall, 3 motors_stopped;
                                                  error: 1 a history ring full */
    const double *walls;                       /* x0 y0 x1 y1: the person's world.seg, segment_list */
    pp_person *people;
    pp_uniform uniform;
    pp_waypoint waypoint;
    double *ppl;                               /* per step: the people's (x, y) */
    double *parts;                             /* per capture: n_parts rows of (x, y, radius, z_bottom, z_top) */
    int32_t *cap_steps;                        /* per capture within a stretch: its step */
} pp_params;

int pp_version(void) { return 2; }

/* Python's float % (CPython float_rem), w != 0. */
static double PYMOD(double v, double w) {
    double mod = fmod(v, w);
    if (mod) {
        if ((w < 0) != (mod < 0)) mod += w;
    } else {
        mod = copysign(0.0, w);
    }
    return mod;
}

/* math.hypot(a, b): CPython's vector_norm of two coordinates (a Veltkamp
 * split, compensated sums, one correction step). */
double py_hypot(double a, double b) {
    const double T27 = 134217729.0; /* ldexp(1.0, 27) + 1.0 */
    double v[2] = {fabs(a), fabs(b)};
    double max = v[1] > v[0] ? v[1] : v[0];
    double x, scale, oldcsum, csum = 1.0, frac1 = 0.0, frac2 = 0.0, frac3 = 0.0, t, hi, lo, h;
    int max_e;
    if (isinf(v[0]) || isinf(v[1])) return INFINITY;
    if (isnan(v[0]) || isnan(v[1])) return NAN;
    if (max == 0.0) return max;
    frexp(max, &max_e);
    if (max_e < -1023) return DBL_MIN * py_hypot(a / DBL_MIN, b / DBL_MIN);
    scale = ldexp(1.0, -max_e);
    for (int i = 0; i < 2; i++) {
        x = v[i] * scale;
        t = x * T27;
        hi = t - (t - x);
        lo = x - hi;
        x = hi * hi;
        oldcsum = csum;
        csum += x;
        frac1 += (oldcsum - csum) + x;
        x = 2.0 * hi * lo;
        oldcsum = csum;
        csum += x;
        frac2 += (oldcsum - csum) + x;
        frac3 += lo * lo;
    }
    h = sqrt(csum - 1.0 + (frac1 + frac2 + frac3));
    x = h;
    t = x * T27;
    hi = t - (t - x);
    lo = x - hi;
    x = -hi * hi;
    oldcsum = csum;
    csum += x;
    frac1 += (oldcsum - csum) + x;
    x = -2.0 * hi * lo;
    oldcsum = csum;
    csum += x;
    frac2 += (oldcsum - csum) + x;
    x = -lo * lo;
    oldcsum = csum;
    csum += x;
    frac3 += (oldcsum - csum) + x;
    x = csum - 1.0 + (frac1 + frac2 + frac3);
    return (h + x / (2.0 * h)) / scale;
}

/* n hypots, for the runner's check against math.hypot. */
void pp_hypot(const double *a, const double *b, double *out, int32_t n) {
    for (int32_t i = 0; i < n; i++) out[i] = py_hypot(a[i], b[i]);
}

/* n dot products a . (cos h, sin h) as Approach.desired forms them, for the
 * runner's check against numpy's dot. */
void pp_dot(const double *a0, const double *a1, const double *h, double *out, int32_t n) {
    for (int32_t i = 0; i < n; i++) out[i] = a0[i] * cos(h[i]) + a1[i] * sin(h[i]);
}

static double wrap(double a) { return PYMOD(a + PI, TWO_PI) - PI; }

/* world.crosses */
static int crosses(double ax, double ay, double bx, double by, const double *seg, int n) {
    double dx = bx - ax, dy = by - ay;
    for (int i = 0; i < n; i++) {
        const double *q = seg + 4 * i;
        double ex = q[2] - q[0], ey = q[3] - q[1];
        double den = dx * ey - dy * ex;
        if (den == 0.0) continue;
        double wx = q[0] - ax, wy = q[1] - ay;
        double u = (wx * ey - wy * ex) / den;
        double s = (wx * dy - wy * dx) / den;
        if (0.0 <= u && u <= 1.0 && 0.0 <= s && s <= 1.0) return 1;
    }
    return 0;
}

/* Person.parts: advance the gait, write the body's rows (1 or 9). */
static double *body_parts(pp_person *p, double *o) {
    double phase = PYMOD(p->gait_phase + PI * py_hypot(p->x - p->gait_x, p->y - p->gait_y) / p->step_length,
                         TWO_PI);
    double x = p->x, y = p->y;
    p->gait_x = x;
    p->gait_y = y;
    p->gait_phase = phase;
    if (!p->walker) {
        o[0] = x; o[1] = y; o[2] = p->radius; o[3] = 0.0; o[4] = p->height;
        return o + 5;
    }
    double fx = cos(p->heading), fy = sin(p->heading);
    double lx = -fy, ly = fx;
    double swing = 0.5 * p->step_length * sin(phase);
    double mid = 0.5 * (p->arm_low + p->shoulder);
#define AT(fwd, left) (o[0] = x + (fwd) * fx + (left) * lx, o[1] = y + (fwd) * fy + (left) * ly)
    AT(0.0, 0.0); o[2] = p->torso_radius; o[3] = p->hip; o[4] = p->height; o += 5;
    for (int k = 0; k < 2; k++) {
        double side = k ? -1.0 : 1.0, s = k ? -swing : swing;
        AT(s, side * p->leg_apart); o[2] = p->leg_radius; o[3] = 0.0; o[4] = p->knee; o += 5;
        AT(0.5 * s, side * p->leg_apart); o[2] = p->leg_radius; o[3] = p->knee; o[4] = p->hip; o += 5;
        double hand = -p->arm_swing * s;
        AT(hand, side * p->arm_apart); o[2] = p->arm_radius; o[3] = p->arm_low; o[4] = mid; o += 5;
        AT(0.5 * hand, side * p->arm_apart); o[2] = p->arm_radius; o[3] = mid; o[4] = p->shoulder; o += 5;
    }
#undef AT
    return o;
}

/* Chaser._square */
static double square(const pp_person *p, double bearing) {
    double w = wrap(p->heading - bearing);
    return bearing + copysign(HALF_PI, w != 0.0 ? w : 1.0);
}

/* Chaser.desired: (heading, speed) into out. */
static void desired(const pp_params *q, int32_t i, pp_person *p, double t, double dx, double dy, double *out) {
    const double *segs = q->walls;
    const int nw = q->n_walls;
    /* hist.append; then pop the front while the second entry is old enough */
    int32_t cap = p->h_cap, tail = (p->h_head + p->h_len) % cap;
    if (p->h_len >= cap) { /* the runner sizes the ring for the reaction time: never here */
        ((pp_params *)q)->error = 1;
        p->h_head = (p->h_head + 1) % cap;
        p->h_len--;
    }
    p->ht[tail] = t; p->hx[tail] = dx; p->hy[tail] = dy;
    p->h_len++;
    double since = t - p->reaction;
    while (p->h_len > 1 && p->ht[(p->h_head + 1) % cap] <= since) {
        p->h_head = (p->h_head + 1) % cap;
        p->h_len--;
    }
    double gx = p->hx[p->h_head], gy = p->hy[p->h_head];
    if (t >= p->next_draw) {
        double lo = PYMAX(2 * p->mean - p->peak, 0.0);
        p->v = q->uniform(i, lo, p->peak);
        p->next_draw = t + p->period;
    }
    if (t < p->t_start) { out[0] = p->heading; out[1] = 0.0; return; }
    double x = p->x, y = p->y;
    double goal_x = gx, goal_y = gy;
    double dist = py_hypot(gx - x, gy - y);
    if (p->reach_hi > 0.0) {
        if (dist < p->approach && !p->approaching)
            p->reach = p->reach_hi > p->reach_lo ? q->uniform(i, p->reach_lo, p->reach_hi) : p->reach_lo;
        p->approaching = dist < p->approach;
        if (p->passes) {
            if (t < p->commit_until) { out[0] = p->commit_heading; out[1] = p->v; return; }
            double b = atan2(gy - y, gx - x);
            if (dist < p->reach) {
                p->commit_heading = square(p, b);
                p->commit_until = t + PYMAX(2 * p->commit_distance, 1.0) / PYMAX(p->v, 0.1);
                out[0] = p->commit_heading; out[1] = p->v; return;
            }
            if (dist < p->approach && !crosses(x, y, gx, gy, segs, nw)) { out[0] = b; out[1] = p->v; return; }
        } else {
            if (dist < p->reach) {
                p->commit_until = -1.0;
                out[0] = atan2(gy - y, gx - x); out[1] = 0.0; return;
            }
            double cap_v = sqrt(2.0 * p->accel * (dist - p->reach));
            if (cap_v < p->v) {
                out[0] = t < p->commit_until ? p->commit_heading : atan2(gy - y, gx - x);
                out[1] = cap_v;
                return;
            }
        }
    }
    if (t < p->commit_until) { out[0] = p->commit_heading; out[1] = p->v; return; }
    if (dist < p->commit_distance && !crosses(x, y, gx, gy, segs, nw)) {
        p->commit_heading = atan2(gy - y, gx - x);
        p->commit_until = t + 2 * p->commit_distance / PYMAX(p->v, 0.1);
        out[0] = p->commit_heading; out[1] = p->v; return;
    }
    if (dist < p->standoff && p->v < p->mean && !crosses(x, y, gx, gy, segs, nw)) {
        double b = atan2(gy - y, gx - x);
        if (p->circles) { out[0] = square(p, b); out[1] = p->v; return; }
        out[0] = b; out[1] = 0.0; return;
    }
    if (p->has_planner && t >= p->replan_at) {
        int blocked = crosses(x, y, goal_x, goal_y, segs, nw);
        p->has_wp = blocked ? q->waypoint(i, x, y, goal_x, goal_y, &p->wp_x) : 0;
        p->replan_at = t + 0.1;
    }
    if (p->has_wp) { goal_x = p->wp_x; goal_y = p->wp_y; }
    out[0] = atan2(goal_y - y, goal_x - x);
    out[1] = p->v;
}

/* people._free_ahead: the floor-plan distance along heading to the first wall. */
static double free_ahead(const pp_params *q, double x, double y, double heading) {
    if (q->n_walls == 0) return INFINITY;
    double d0 = cos(heading), d1 = sin(heading), best = INFINITY;
    for (int i = 0; i < q->n_walls; i++) {
        const double *sg = q->walls + 4 * i;
        double e0 = sg[2] - sg[0], e1 = sg[3] - sg[1];
        double den = d0 * e1 - d1 * e0;
        double w0 = sg[0] - x, w1 = sg[1] - y;
        double u = (w0 * e1 - w1 * e0) / den;
        double s = (w0 * d1 - w1 * d0) / den;
        double v = (u > 0 && s >= 0 && s <= 1) ? u : INFINITY;
        if (v < best) best = v;
    }
    return best;
}

/* Approach.desired: (heading, speed) into out. */
static void approach_desired(const pp_params *q, pp_person *p, double t, double dx, double dy, double *out) {
    if (p->aim_until > 0.0) {
        double ex = dx - p->x, ey = dy - p->y;
        if (py_hypot(ex, ey) > p->aim_until) {
            p->target_x = dx;
            p->target_y = dy;
            p->dir = atan2(ey, ex);
        } else {
            p->aim_until = 0.0;
        }
    }
    if (t < p->t_start) { out[0] = p->dir; out[1] = 0.0; return; }
    double v = p->v;
    if (p->ramp_time > 0) v = PYMIN(v, p->v * (t - p->t_start) / p->ramp_time);
    double ahead;
    if (p->through) {
        ahead = free_ahead(q, p->x, p->y, p->dir) - p->radius - 0.05;
    } else {
        ahead = (p->target_x - p->x) * cos(p->dir) + (p->target_y - p->y) * sin(p->dir); /* np.dot of two */
        ahead += p->stop_offset;
    }
    out[0] = p->dir;
    out[1] = PYMIN(v, sqrt(2 * p->brake * PYMAX(ahead, 0.0)));
}

/* Circle.desired: (heading, speed) into out. */
static void circle_desired(pp_person *p, double t, double dx, double dy, double *out) {
    if (p->follow) { p->cx = dx; p->cy = dy; }
    if (t >= p->next_rev) {
        p->sense = -p->sense;
        p->next_rev = t + (p->i_exp < p->n_exp ? p->exps[p->i_exp++] : NAN);
    }
    double ang = atan2(p->y - p->cy, p->x - p->cx);
    if (p->wander_sd > 0.0 && t > p->t_aim) { /* Circle._aimed_radius */
        double a = exp(-(t - p->t_aim) / p->tau);
        double z = p->i_norm < p->n_norm ? p->norms[p->i_norm++] : NAN;
        p->r_aim = p->circle_r + a * (p->r_aim - p->circle_r) + p->wander_sd * sqrt(1.0 - a * a) * z;
        p->r_aim = PYMAX(p->r_aim, 0.5 * p->circle_r);
        p->t_aim = t;
    }
    double rad_err = py_hypot(p->x - p->cx, p->y - p->cy) - p->r_aim;
    out[0] = ang + p->sense * (HALF_PI + atan(2.0 * rad_err));
    out[1] = p->v;
}

/* Person._respect_walls: the position after the step into (nx, ny). */
static void respect_walls(const pp_params *q, pp_person *p, double *nxp, double *nyp) {
    const double *segs = q->walls;
    const int nw = q->n_walls;
    double nx = *nxp, ny = *nyp;
    if (nw == 0) return;
    double h0 = py_hypot(p->x - p->clear_x, p->y - p->clear_y), h1 = py_hypot(nx - p->clear_x, ny - p->clear_y);
    if (p->clear - (h1 > h0 ? h1 : h0) > p->radius + 1e-9) return;
    if (crosses(p->x, p->y, nx, ny, segs, nw)) {
        p->speed = 0.0;
        *nxp = p->x;
        *nyp = p->y;
        return;
    }
    double r = p->radius;
    p->clear_x = nx;
    p->clear_y = ny;
    p->clear = nearest(nx, ny, segs, nw);
    if (p->clear >= r) return;
    for (int it = 0; it < 2; it++) {
        double best = INFINITY, bx = 0.0, by = 0.0, nxn = 0.0, nyn = 0.0;
        for (int w = 0; w < nw; w++) {
            const double *sg = segs + 4 * w;
            double x0 = sg[0], y0 = sg[1], x1 = sg[2], y1 = sg[3];
            double ex = x1 - x0, ey = y1 - y0;
            double ee = PYMAX(ex * ex + ey * ey, 1e-12);
            double s = PYMIN(PYMAX(((nx - x0) * ex + (ny - y0) * ey) / ee, 0.0), 1.0);
            double cx = x0 + s * ex, cy = y0 + s * ey;
            double d = py_hypot(nx - cx, ny - cy);
            if (d < best) {
                best = d; bx = cx; by = cy;
                if (d > 1e-9) {
                    nxn = (nx - cx) / d;
                    nyn = (ny - cy) / d;
                } else {
                    nxn = -ey / sqrt(ee);
                    nyn = ex / sqrt(ee);
                }
            }
        }
        if (best >= r) break;
        nx = bx + nxn * r;
        ny = by + nyn * r;
    }
    *nxp = nx;
    *nyp = ny;
}

static void want_of(const pp_params *q, int32_t i, pp_person *p, double t, double dx, double dy, double *want) {
    if (p->kind == CHASER)
        desired(q, i, p, t, dx, dy, want);
    else if (p->kind == APPROACH)
        approach_desired(q, p, t, dx, dy, want);
    else
        circle_desired(p, t, dx, dy, want);
}

/* Person.step (and Circle.step's reversal on the spot) */
static void person_step(const pp_params *q, int32_t i, pp_person *p, double t, double dt, double dx, double dy) {
    double want[2];
    want_of(q, i, p, t, dx, dy, want);
    if (p->kind == CIRCLE) {
        if (fabs(wrap(want[0] - p->heading)) > HALF_PI) { /* a stop-and-go on the spot */
            p->speed -= p->accel * dt;
            if (p->speed <= 0) {
                p->speed = 0.0;
                p->heading = want[0];
            }
            double nx = p->x + p->speed * cos(p->heading) * dt;
            double ny = p->y + p->speed * sin(p->heading) * dt;
            respect_walls(q, p, &nx, &ny);
            p->x = nx;
            p->y = ny;
            return;
        }
        want_of(q, i, p, t, dx, dy, want); /* super().step asks desired again */
    }
    double heading = p->heading, want_speed = want[1];
    double err = PYMOD(want[0] - heading + PI, TWO_PI) - PI;
    double a = fabs(err);
    double c = cos(HALF_PI < a ? HALF_PI : a);
    want_speed *= c > 0.0 ? c : 0.0;
    double lim = p->turn_rate * dt;
    double turn = -lim > err ? -lim : err;
    heading = PYMOD(heading + (lim < turn ? lim : turn) + PI, TWO_PI) - PI;
    p->heading = heading;
    double dv = p->accel * dt;
    double speed = p->speed;
    double lo = speed - dv, hi = speed + dv;
    speed = lo > want_speed ? lo : want_speed;
    speed = hi < speed ? hi : speed;
    p->speed = speed;
    double nx = p->x + speed * cos(heading) * dt;
    double ny = p->y + speed * sin(heading) * dt;
    respect_walls(q, p, &nx, &ny);
    p->x = nx;
    p->y = ny;
}

/* The people's parts now, in person order (a capture). */
void pp_parts(pp_params *q, double *out) {
    for (int32_t i = 0; i < q->n_people; i++) out = body_parts(&q->people[i], out);
}

/* The runner's steps k0 .. k0 + n - 1 after flightloop.c flew them: at each
 * step, a capture when it is the next capture step (*ci indexes caps, the
 * steps; its parts into q->parts, its step into q->cap_steps), the people's
 * steps toward the drone's position (pose rows of 6), their log, the
 * separation and catch tests, then the crash test on the flight loop's
 * flags. Returns the number of captures; q->crash_step is the step after
 * which the run ends (stop_on_crash), else -1. */
int32_t pp_run(pp_params *q, int32_t k0, int32_t n, const double *pose, const uint8_t *flags,
               const int32_t *caps, int32_t *ci) {
    const double dt = q->dt;
    int32_t ncap = 0;
    double *parts = q->parts;
    q->crash_step = -1;
    for (int32_t j = k0; j < k0 + n; j++) {
        double x = pose[6 * j], y = pose[6 * j + 1];
        if (j == caps[*ci]) {
            parts = q->parts + 5 * (long)q->n_parts * ncap;
            pp_parts(q, parts);
            q->cap_steps[ncap++] = j;
            (*ci)++;
        }
        double tj = j * dt;
        for (int32_t i = 0; i < q->n_people; i++) person_step(q, i, &q->people[i], tj, dt, x, y);
        double *row = q->ppl + 2 * (long)q->n_people * j;
        for (int32_t i = 0; i < q->n_people; i++) {
            row[2 * i] = q->people[i].x;
            row[2 * i + 1] = q->people[i].y;
        }
        for (int32_t i = 0; i < q->n_people; i++) {
            const pp_person *p = &q->people[i];
            double d = py_hypot(x - p->x, y - p->y);
            double sep = d - p->radius;
            if (sep < q->min_sep) q->min_sep = sep;
            if (d < p->capture && q->outcome == 0) q->outcome = 1;
        }
        uint8_t f = flags[j];
        if (q->outcome == 0 && f) q->outcome = (f & 1) ? 2 : 3;
        if (q->outcome != 0 && !q->crashed) {
            q->crashed = 1;
            q->crash_x = x;
            q->crash_y = y;
            q->crash_step = j;
            if (q->stop_on_crash) return ncap;
        }
    }
    return ncap;
}
