/* The deck's cast and zone reduction in C: ToFDeck.ideal_full's numpy path
 * (eval/sim/sensor.py: _cast, _merge, ideal_full), operation for operation in
 * double precision, so that the frames are the same to the last bit.
 *
 * Built at run time by catchme.eval.sim.native (-O2 -ffp-contract=off: no
 * fused multiply-add, every product and sum rounded as numpy rounds it).
 * The attitude matrix and the rotated rays and origins (tof_pose) are
 * numpy's matrix products as this machine's BLAS rounds them, each entry a
 * chain of fused multiply-adds (explicit fma() calls): ToFDeck uses them only
 * after checking them against numpy's to the bit, else numpy's products run.
 * What stays in Python: the cosines and sines of the attitude, the static room
 * tables (numpy's cos and sin), the faces' reach test where a face lies within
 * 1e-9 m of its limit (tof_frame returns 1 and is called again with the
 * faces Python chose), and the noise (corrupt).
 *
 * The field-of-view tests (tof_fan, seen_segment, seen_circle) only skip a
 * face, top or body part no ray of a sensor can meet; they never decide a hit.
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>

#define ZONES 64
#define WHITE 0.88
#define MARGIN 1e-6 /* sensor.py _MARGIN */
#define PI_ 3.141592653589793 /* math.pi */

typedef struct {
    int32_t n_sub, lambert, perpendicular, has_ceiling;
    int32_t n_walls, n_tops, n_static, pad;
    double range_white, min_range, person_mix_min, person_reflectance;
    double floor, ceiling, floor_reach, ceiling_reach;
    double far;               /* above every range limit (m) */
    const double *axis_cos4;  /* (4, S*64) */
    const double *fan_dirs;   /* (20, 3): the 4 axes, then 4 x 4 corners */
    const double *seg;        /* (W, 2, 2) */
    const double *px, *py, *ex, *ey, *ee, *wall_reach, *zlo, *zhi, *el; /* (W,) */
    const double *inv_el;     /* (W,): 1 / el, for bounds only */
    const double *tops;       /* (T, 6): cx, cy, hx, hy, yaw, z */
    const double *top_cos, *top_sin, *top_radius; /* (T,) */
    const double *refl;       /* (n_static,): floor, ceiling, faces, tops */
    double *t, *cosi;         /* work, (S*64,) each */
    double *dx, *dy, *dz;     /* work, (S*64,) each: one sensor's rays */
    int32_t *win;             /* work, (S*64,) */
    int64_t *keep;            /* work, (W,) */
} tof_cfg;

int tof_version(void);
int tof_within_reach(const tof_cfg *c, const double *org4, int64_t *keep);
int tof_frame(const tof_cfg *c, const double *dirs, const double *org4, const double *r,
              const double *pp, int32_t n_pp, int32_t pp_cols, const int64_t *keep, int32_t n_keep,
              double *dist, double *lim, uint8_t *person);

void tof_pose(double cy, double sy, double ca, double sa, double cb, double sb, double x, double y, double z,
              const double *rays, int32_t n_rays, const double *body, double *r, double *dirs, double *org4);
void tof_noise_arg(const double *k, const double *d, const double *limit, double *arg, int32_t n);
void tof_noise(const double *k, const double *d, const double *limit, const uint8_t *person,
               const double *noise, const double *u, const double *e, double *out, int32_t n);

int tof_version(void) { return 4; }

/* numpy's (n, 3) @ (3, 3) product a @ b.T (b: the right factor's columns as
 * rows), as the BLAS kernel here computes it: fma(a2, b2, fma(a1, b1, a0 *
 * b0)) per entry. fma() is exact on every machine; where the CPU has the
 * instruction, the kernel is built for it (a libm call per entry costs more
 * than the cast). */
#if defined(__GNUC__) && (defined(__x86_64__) || defined(__i386__))
#define FMA_KERNEL 1
__attribute__((target("fma"))) static void mul_t_fma(const double *a, int32_t n, const double *b, double *out)
{
    for (int32_t i = 0; i < n; i++) {
        const double *ai = a + 3 * i;
        for (int j = 0; j < 3; j++) {
            const double *bj = b + 3 * j;
            out[3 * i + j] = fma(ai[2], bj[2], fma(ai[1], bj[1], ai[0] * bj[0]));
        }
    }
}
#endif

static void mul_t(const double *a, int32_t n, const double *b, double *out)
{
#ifdef FMA_KERNEL
    if (__builtin_cpu_supports("fma")) {
        mul_t_fma(a, n, b, out);
        return;
    }
#endif
    for (int32_t i = 0; i < n; i++) {
        const double *ai = a + 3 * i;
        for (int j = 0; j < 3; j++) {
            const double *bj = b + 3 * j;
            out[3 * i + j] = fma(ai[2], bj[2], fma(ai[1], bj[1], ai[0] * bj[0]));
        }
    }
}

/* sensor.attitude_matrix (ry @ rx @ rz from the cosines and sines), then
 * rays @ r.T into dirs and body @ r.T + (x, y, z) into org4 (_cast_native). */
void tof_pose(double cy, double sy, double ca, double sa, double cb, double sb, double x, double y, double z,
              const double *rays, int32_t n_rays, const double *body, double *r, double *dirs, double *org4)
{
    const double rz[9] = {cy, -sy, 0.0, sy, cy, 0.0, 0.0, 0.0, 1.0};
    const double ry[9] = {ca, 0.0, sa, 0.0, 1.0, 0.0, -sa, 0.0, ca};
    const double rx[9] = {1.0, 0.0, 0.0, 0.0, cb, sb, 0.0, -sb, cb};
    double m[9], rxt[9], rzt[9];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            rxt[3 * j + i] = rx[3 * i + j];
            rzt[3 * j + i] = rz[3 * i + j];
        }
    mul_t(ry, 3, rxt, m); /* ry @ rx */
    mul_t(m, 3, rzt, r);  /* (ry @ rx) @ rz */
    mul_t(rays, n_rays, r, dirs);
    mul_t(body, 4, r, org4);
    for (int i = 0; i < 4; i++) {
        org4[3 * i] += x;
        org4[3 * i + 1] += y;
        org4[3 * i + 2] += z;
    }
}

/* sensor.py _Room.within_reach, in floats: the kept faces' count, or -1 when
 * a face lies within 1e-9 m of its limit (Python then decides). */
int tof_within_reach(const tof_cfg *c, const double *o, int64_t *keep)
{
    double cx = (o[0] + o[3] + o[6] + o[9]) / 4, cy = (o[1] + o[4] + o[7] + o[10]) / 4;
    double spread = 0.0;
    int n = 0;
    for (int q = 0; q < 4; q++) {
        double a = fabs(o[3 * q] - cx), b = fabs(o[3 * q + 1] - cy);
        double m = a > b ? a : b;
        if (q == 0 || m > spread) spread = m;
    }
    for (int i = 0; i < c->n_walls; i++) {
        double wx = cx - c->px[i], wy = cy - c->py[i];
        double s = (wx * c->ex[i] + wy * c->ey[i]) / c->ee[i];
        s = s < 0.0 ? 0.0 : (s > 1.0 ? 1.0 : s);
        double d = hypot(wx - s * c->ex[i], wy - s * c->ey[i]), limit = c->wall_reach[i] + spread;
        if (d <= limit - 1e-9) keep[n++] = i;
        else if (d <= limit + 1e-9) return -1;
    }
    return n;
}

/* sensor.py ToFDeck._fan: three half-plane normals per sensor, (4, 3, 2). */
static void tof_fan(const tof_cfg *c, const double *r, double nrm[4][3][2])
{
    double v[20][3];
    for (int i = 0; i < 20; i++)
        for (int j = 0; j < 3; j++)
            v[i][j] = c->fan_dirs[3 * i] * r[3 * j] + c->fan_dirs[3 * i + 1] * r[3 * j + 1]
                      + c->fan_dirs[3 * i + 2] * r[3 * j + 2];
    for (int k = 0; k < 4; k++) {
        double phi = atan2(v[k][1], v[k][0]), half = 0.0;
        for (int q = 0; q < 4; q++) {
            const double *w = v[4 + 4 * k + q];
            double a = fmod(atan2(w[1], w[0]) - phi + PI_, 2 * PI_);
            if (a < 0) a += 2 * PI_;
            a = fabs(a - PI_);
            if (a > half) half = a;
        }
        half += MARGIN;
        if (half < 0.5 * PI_ - 1e-3) {
            double a = phi + 0.5 * PI_ - half, b = phi - 0.5 * PI_ + half;
            nrm[k][0][0] = cos(a), nrm[k][0][1] = sin(a);
            nrm[k][1][0] = cos(b), nrm[k][1][1] = sin(b);
            nrm[k][2][0] = cos(phi), nrm[k][2][1] = sin(phi);
        } else {
            for (int h = 0; h < 3; h++) nrm[k][h][0] = nrm[k][h][1] = 0.0;
        }
    }
}

/* sensor.py _segments_seen for one face and one sensor. */
static int seen_segment(const double *seg, double ox, double oy, double nrm[3][2])
{
    double ax = seg[0] - ox, ay = seg[1] - oy, bx = seg[2] - ox, by = seg[3] - oy;
    for (int h = 0; h < 3; h++)
        if (ax * nrm[h][0] + ay * nrm[h][1] < -1e-9 && bx * nrm[h][0] + by * nrm[h][1] < -1e-9) return 0;
    return 1;
}

/* sensor.py _circles_seen for one circle and one sensor (fx, fy: sensor minus centre). */
static int seen_circle(double fx, double fy, double radius, double nrm[3][2])
{
    for (int h = 0; h < 3; h++)
        if (fx * nrm[h][0] + fy * nrm[h][1] > radius + 1e-9) return 0;
    return 1;
}

/* ideal_full's range limit of a ray's target w (its incidence cosine cos,
 * a face's not yet over the face's length), numpy's arithmetic. */
static double range_limit(const tof_cfg *c, int w, double cos, int first_top)
{
    double refl = w < c->n_static ? c->refl[w] : c->person_reflectance;
    if (c->lambert) {
        const double cw = (w >= 2 && w < first_top) ? cos / c->el[w - 2] : cos;
        refl = refl * cw;
    }
    return c->range_white * sqrt(refl / WHITE);
}

/* One frame set: dist, lim (4, 64) doubles and person (4, 64) bytes, as
 * ToFDeck.ideal_full returns them (NaN / inf / 0 for zones without a target).
 * dirs: the rotated rays, sub-ray major (S, 4, 64, 3); org4: the sensors'
 * origins (4, 3); r: the attitude matrix (3, 3), for the field-of-view tests;
 * pp: body parts (n_pp, pp_cols), pp_cols 4 (cylinders) or 5; keep: the
 * faces within reach (NULL: tested here). Returns 0, or 1 when the reach test
 * needs Python's arithmetic (nothing written). */
int tof_frame(const tof_cfg *c, const double *dirs, const double *org4, const double *r,
              const double *pp, int32_t n_pp, int32_t pp_cols, const int64_t *keep, int32_t n_keep,
              double *dist, double *lim, uint8_t *person)
{
    const int S = c->n_sub, R = S * ZONES;
    double *t = c->t, *cosi = c->cosi;
    int32_t *win = c->win;
    if (keep == NULL) {
        if (c->n_walls) {
            n_keep = tof_within_reach(c, org4, c->keep);
            if (n_keep < 0) return 1;
        } else {
            n_keep = 0;
        }
        keep = c->keep;
    }
    double zmin = org4[2], zmax = org4[2];
    for (int k = 1; k < 4; k++) {
        if (org4[3 * k + 2] < zmin) zmin = org4[3 * k + 2];
        if (org4[3 * k + 2] > zmax) zmax = org4[3 * k + 2];
    }
    const int floor_on = zmin - c->floor < c->floor_reach;
    const int ceil_on = c->has_ceiling && c->ceiling - zmax < c->ceiling_reach;
    double nrm[4][3][2];
    if (n_keep || c->n_tops || n_pp) tof_fan(c, r, nrm);
    const int first_top = c->n_static - c->n_tops;
    for (int k = 0; k < 4; k++) {
        const double ox = org4[3 * k], oy = org4[3 * k + 1], oz = org4[3 * k + 2];
        double *restrict dxs = c->dx, *restrict dys = c->dy, *restrict dzs = c->dz;
        for (int s = 0; s < S; s++)
            for (int z = 0; z < ZONES; z++) {
                const double *d = dirs + 3 * (s * 4 * ZONES + k * ZONES + z);
                dxs[s * ZONES + z] = d[0], dys[s * ZONES + z] = d[1], dzs[s * ZONES + z] = d[2];
            }
        /* floor and ceiling planes */
        for (int i = 0; i < R; i++) {
            const double dz = dzs[i];
            double tt;
            if (floor_on || ceil_on) {
                double num = dz < 0 ? (floor_on ? c->floor - oz : NAN) : (ceil_on ? c->ceiling - oz : NAN);
                tt = num / dz;
                if (floor_on && ceil_on) {
                    if (dz == 0) tt = INFINITY;
                } else if (isnan(tt) || dz == 0) {
                    tt = INFINITY;
                }
                win[i] = dz < 0 ? 0 : 1;
            } else {
                tt = INFINITY;
                win[i] = 0;
            }
            t[i] = tt;
            cosi[i] = fabs(dz);
        }
        /* vertical faces within reach, in face order */
        for (int q = 0; q < n_keep; q++) {
            const int j = (int)keep[q];
            if (!seen_segment(c->seg + 4 * j, ox, oy, nrm[k])) continue;
            const double ex = c->ex[j], ey = c->ey[j], wx = c->px[j] - ox, wy = c->py[j] - oy;
            const double zlo = c->zlo[j], zhi = c->zhi[j];
            const double aw = wx * ey - wy * ex;
            for (int i = 0; i < R; i++) {
                const double ddx = dxs[i], ddy = dys[i], dz = dzs[i];
                double den = ddx * ey;
                den -= ddy * ex;
                /* a quotient of opposite signs, or of a zero, is never > 1e-9 */
                if (!(aw > 0 ? den > 0 : (aw < 0 && den < 0))) continue;
                /* the quotient above the ray's hit so far by far more than its
                 * rounding: not nearer (no division needed to know) */
                if (fabs(aw) > fabs(den) * t[i] * (1 + 1e-12)) continue;
                const double tw = aw / den;
                /* A face that is not nearer than the ray's hit so far changes
                 * nothing (the merge keeps the earlier target on a tie). */
                if (!(tw > 1e-9 && tw < t[i])) continue;
                double sw = wx * ddy;
                sw -= wy * ddx;
                sw /= den;
                double zw = tw * dz;
                zw += oz;
                if (sw >= 0 && sw <= 1 && zw >= zlo && zw <= zhi) {
                    t[i] = tw;
                    win[i] = 2 + j;
                    cosi[i] = fabs(den); /* over the face's length below */
                }
            }
        }
        /* box tops, seen from above */
        for (int q = 0; q < c->n_tops; q++) {
            const double *tp = c->tops + 6 * q;
            const double cx = tp[0], cy = tp[1], hx = tp[2], hy = tp[3], zt = tp[5];
            if (!(oz > zt) || !seen_circle(ox - cx, oy - cy, c->top_radius[q], nrm[k])) continue;
            const double ct = c->top_cos[q], st = c->top_sin[q];
            for (int i = 0; i < R; i++) {
                const double ddz = dzs[i];
                double tt = ddz < 0 ? (zt - oz) / ddz : INFINITY;
                double px = ox + tt * dxs[i] - cx;
                double py = oy + tt * dys[i] - cy;
                int inside = fabs(ct * px + st * py) <= hx && fabs((-st) * px + ct * py) <= hy;
                if (!(inside && tt > 0)) tt = INFINITY;
                if (tt < t[i]) {
                    t[i] = tt;
                    win[i] = first_top + q;
                    cosi[i] = fabs(ddz);
                }
            }
        }
        /* people: vertical cylinders, hit from outside only */
        for (int q = 0; q < n_pp; q++) {
            const double *p = pp + (ptrdiff_t)pp_cols * q;
            const double fx = ox - p[0], fy = oy - p[1], rr = p[2];
            const double c2 = fx * fx + fy * fy - rr * rr;
            if (!(c2 > 0) || !seen_circle(fx, fy, rr, nrm[k])) continue;
            const double lo = pp_cols >= 5 ? p[3] : c->floor, hi = pp_cols >= 5 ? p[4] : p[3];
            for (int i = 0; i < R; i++) {
                const double ddx = dxs[i], ddy = dys[i];
                const double a = ddx * ddx + ddy * ddy;
                const double b = fx * ddx + fy * ddy;
                const double disc = b * b - a * c2;
                /* a miss (NaN) or a hit behind (b >= 0: -b - sqrt <= 0) is never > 0 */
                if (b >= 0 || !(disc >= 0)) continue;
                double tq = (-b - sqrt(disc)) / a;
                const double zp = oz + tq * dzs[i];
                tq = (tq > 0 && zp >= lo && zp <= hi) ? tq : INFINITY;
                if (tq < t[i]) {
                    t[i] = tq;
                    win[i] = c->n_static + q;
                    if (c->lambert) {
                        const double nx = (fx + tq * ddx) / rr, ny = (fy + tq * ddy) / rr;
                        cosi[i] = fabs(nx * ddx + ny * ddy);
                    }
                }
            }
        }
        /* ideal_full: reflectance, range limit, depth, range tests. A depth
         * beyond every limit (far) is out of range whatever the target; a depth
         * whose square is clear of the limit's square by far more than their
         * rounding (1e-9 of it) is decided without the limit; the others, and
         * each zone's reported ray below, take the limit as numpy computes it. */
        const double *axc = c->axis_cos4 + (ptrdiff_t)k * R;
        const double K = c->range_white * c->range_white / WHITE;
        const int first_part = c->n_static;
        for (int i = 0; i < R; i++) {
            double tt = t[i];
            if (c->perpendicular) tt = tt * axc[i];
            if (!(tt <= c->far)) {
                t[i] = INFINITY;
                continue;
            }
            const int w = win[i];
            double ra = w < first_part ? c->refl[w] : c->person_reflectance;
            if (c->lambert) ra *= (w >= 2 && w < first_top) ? cosi[i] * c->inv_el[w - 2] : cosi[i];
            const double q = ra * K, t2 = tt * tt;
            int in;
            if (t2 < q * (1 - 1e-9)) in = 1;
            else if (t2 > q * (1 + 1e-9)) in = 0;
            else in = tt <= range_limit(c, w, cosi[i], first_top);
            t[i] = (in && tt >= c->min_range) ? tt : INFINITY;
        }
        if (c->person_mix_min > 0) {
            for (int z = 0; z < ZONES; z++) {
                int on = 0;
                for (int s = 0; s < S; s++) {
                    const int i = s * ZONES + z;
                    on += win[i] >= c->n_static && isfinite(t[i]);
                }
                if ((double)on / S < c->person_mix_min)
                    for (int s = 0; s < S; s++) {
                        const int i = s * ZONES + z;
                        if (win[i] >= c->n_static && isfinite(t[i])) t[i] = INFINITY;
                    }
            }
        }
        /* the closest sub-ray of each zone (the first of equals) */
        for (int z = 0; z < ZONES; z++) {
            int best = z;
            for (int s = 1; s < S; s++)
                if (t[s * ZONES + z] < t[best]) best = s * ZONES + z;
            const int o = k * ZONES + z;
            if (t[best] == INFINITY) {
                dist[o] = NAN;
                lim[o] = INFINITY;
                person[o] = 0;
            } else {
                dist[o] = t[best];
                lim[o] = range_limit(c, win[best], cosi[best], first_top);
                person[o] = win[best] >= c->n_static;
            }
        }
    }
    return 0;
}

/* sensor.py corrupt and valid_probability, in two halves around numpy's exp
 * (whose rounding is numpy's own): first the exponent's argument,
 * -clip(z, -50, 50) with z = (limit - width / 2 - d) / max(width / 4, 1e-9);
 * k = (width / 2, max(width / 4, 1e-9)). NaN passes as np.maximum passes it. */
void tof_noise_arg(const double *k, const double *d, const double *limit, double *arg, int32_t n)
{
    for (int32_t i = 0; i < n; i++) {
        double z = (limit[i] - k[0] - d[i]) / k[1];
        z = z < -50.0 ? -50.0 : z;
        z = z > 50.0 ? 50.0 : z;
        arg[i] = -z;
    }
}

/* Then the noisy frame: e = exp(arg); k = (noise_abs, noise_rel, near_drop,
 * person_near_drop, near_range, max(near_range, 1e-9), 1 - p_dropout,
 * min_range); noise and u: the frame's draws. */
void tof_noise(const double *k, const double *d, const double *limit, const uint8_t *person,
               const double *noise, const double *u, const double *e, double *out, int32_t n)
{
    for (int32_t i = 0; i < n; i++) {
        const double di = d[i];
        const double o = di + noise[i] * (k[0] + k[1] * di);
        const double far = 1 / (1 + e[i]);
        double x = (k[4] - di) / k[5];
        x = x < 0.0 ? 0.0 : x;
        x = x > 1.0 ? 1.0 : x;
        const double near = (person[i] ? k[3] : k[2]) * x;
        const double pv = di <= limit[i] ? k[6] * (1 - near) * far : 0.0;
        out[i] = (isfinite(di) && u[i] < pv && o > k[7]) ? o : NAN;
    }
}
