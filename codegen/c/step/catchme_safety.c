/* The MPC's safety layer in float32: see catchme_safety.h and mpc/safety.py. */
#include "catchme_safety.h"

#include <math.h>

#define NSEG CATCHME_SAFETY_SEGMENTS
#define LOOKED ((uint32_t)(CATCHME_SAFETY_LOOKED))
#define TWO_PI 6.28318530717958647692f
#if NSEG % 4 != 0 || ((NSEG / 4) & (NSEG / 4 - 1)) != 0 || NSEG > 32
#error "segment_of turns by quarters; use[] holds a slot's segments in 32 bits"
#endif

static int finitef_(float v) { return isfinite(v) != 0; }

static float clampf_(float v, float lo, float hi) { return v < lo ? lo : (v > hi ? hi : v); }

/* free[] -> unknown NaN, else in [0.01, range_cap] (as mpc.safety._clean_free). */
static void clean_free(const catchme_safety_config_t *cfg, const float free[NSEG], float out[NSEG])
{
    for (int j = 0; j < NSEG; j++) {
        float f = free[j];
        if (isinf(f) && f > 0.0f) f = cfg->range_cap;
        if (!finitef_(f)) {
            out[j] = NAN;
            continue;
        }
        out[j] = clampf_(f, 0.01f, cfg->range_cap);
    }
}

static float allowed_speed(const catchme_safety_config_t *cfg, float d)
{
    float s = d - cfg->margin;
    float a = cfg->brake_accel, t = cfg->reaction_time;
    if (s < 0.0f) s = 0.0f;
    return a * (sqrtf(t * t + 2.0f * s / a) - t);
}

/* The bound toward a point at distance d along (nx, ny), with the braking term. */
static inline __attribute__((always_inline)) float bound(const catchme_safety_config_t *cfg, float d, float nx, float ny,
                                                         const float v[2])
{
    float b = allowed_speed(cfg, d);
    float over = v[0] * nx + v[1] * ny - b;
    if (over > 0.0f) b -= cfg->velocity_gain * over;
    return b > 0.0f ? b : 0.0f;
}

#ifdef CATCHME_SAFETY_SEG_COS
/* The step's build: cos and sin of the generated config's seg_angle and of
 * the segment boundaries, generated with it (codegen.step.safety_header):
 * constants in flash, no RAM. */
static const float seg_cos[NSEG] = CATCHME_SAFETY_SEG_COS, seg_sin[NSEG] = CATCHME_SAFETY_SEG_SIN;
static const float edge_cos[NSEG / 4 + 1] = CATCHME_SAFETY_EDGE_COS;

static void seg_trig(const catchme_safety_config_t *cfg) { (void)cfg; }
#else
/* cos and sin of cfg->seg_angle and of the segment boundaries, computed
 * again only when the angles change: no trigonometry in a step's loops. */
static float trig_angle[NSEG], seg_cos[NSEG], seg_sin[NSEG], edge_cos[NSEG / 4 + 1];
static int trig_ready;

static void seg_trig(const catchme_safety_config_t *cfg)
{
    int same = trig_ready;
    for (int j = 0; j < NSEG; j++)
        same = same && trig_angle[j] == cfg->seg_angle[j];
    if (same) return;
    for (int j = 0; j < NSEG; j++) {
        trig_angle[j] = cfg->seg_angle[j];
        seg_cos[j] = cosf(cfg->seg_angle[j]);
        seg_sin[j] = sinf(cfg->seg_angle[j]);
    }
    for (int m = 0; m <= NSEG / 4; m++) edge_cos[m] = cosf((float)m * (TWO_PI / (float)NSEG));
    trig_ready = 1;
}
#endif

/* floor(mod(atan2(by, bx), 2 pi) / (2 pi / NSEG)) without atan2f: a half
 * turn and a quarter turn are exact, then a search over the quadrant's
 * boundaries m w (cross-product signs, sin(m w) = cos((NSEG/4 - m) w)).
 * Inlined and its search unrolled: it runs once a remembered point (the
 * layer's largest loop), where a call and the loop's counting cost about
 * as much as the search. */
static inline __attribute__((always_inline)) int segment_of(float bx, float by)
{
    int seg = 0, q = NSEG / 4, m = 0;
    if (bx == 0.0f && by == 0.0f) return 0; /* atan2(0, 0) = 0 */
    if (by < 0.0f) { /* (pi, 2 pi): turn by -pi */
        bx = -bx;
        by = -by;
        seg = NSEG / 2;
    } else if (by == 0.0f && bx < 0.0f) {
        return NSEG / 2; /* pi (also atan2(-0, x < 0) = -pi, mod 2 pi) */
    }
    if (bx <= 0.0f) { /* [pi/2, pi): turn by -pi/2 */
        float t = bx;
        bx = by;
        by = -t;
        seg += q;
    }
#pragma GCC unroll 8
    for (int step = q / 2; step > 0; step /= 2) /* the last boundary at or below the angle, by halves */
        if (by * edge_cos[m + step] - bx * edge_cos[q - m - step] >= 0.0f) m += step;
    return seg + m;
}

static int frames_of(const catchme_safety_config_t *cfg)
{
    int k = cfg->memory_frames;
    return k < 1 ? 1 : (k > CATCHME_SAFETY_MAX_FRAMES ? CATCHME_SAFETY_MAX_FRAMES : k);
}

void catchme_safety_reset(catchme_safety_memory_t *mem)
{
    __builtin_memset(mem, 0, sizeof *mem); /* points, shifts, seen masks: 0 (+0.0f is all-zero bits) */
    for (int k = 0; k < CATCHME_SAFETY_MAX_FRAMES; k++) mem->age[k] = INFINITY;
}

void catchme_safety_update(const catchme_safety_config_t *cfg, catchme_safety_memory_t *mem,
                           const float free[NSEG], float yaw, float shift_x, float shift_y, float elapsed)
{
    int nk = frames_of(cfg);
    float f[NSEG];
    float dx = finitef_(shift_x) ? clampf_(shift_x, -1.0f, 1.0f) : 0.0f;
    float dy = finitef_(shift_y) ? clampf_(shift_y, -1.0f, 1.0f) : 0.0f;
    float el = (finitef_(elapsed) && elapsed > 0.0f) ? elapsed : 0.0f;
    int slot = 0;
    float slot_age = -INFINITY;
    float cy, sy;
    if (!finitef_(yaw)) yaw = 0.0f;
    seg_trig(cfg);
    cy = cosf(yaw);
    sy = sinf(yaw);
    for (int k = 0; k < nk; k++) {
        float a = mem->age[k] + el, youngest;
        mem->sx[k] += dx;
        mem->sy[k] += dy;
        if (a > cfg->memory_time) a = INFINITY;
        mem->age[k] = a;
        youngest = mem->seen[k] ? a : INFINITY; /* the youngest point's age (Python: age.min per slot) */
        if (youngest > slot_age) { /* the oldest frame's slot; the first empty one */
            slot_age = youngest;
            slot = k;
        }
    }
    clean_free(cfg, free, f);
    mem->sx[slot] = 0.0f;
    mem->sy[slot] = 0.0f;
    mem->seen[slot] = 0u;
    for (int j = 0; j < NSEG; j++) {
        if (finitef_(f[j]) && ((LOOKED >> j) & 1u)) { /* only where a zone looks: at most LOOKED_COUNT a slot */
            /* the direction seg_angle + yaw */
            mem->x[slot][j] = f[j] * (seg_cos[j] * cy - seg_sin[j] * sy);
            mem->y[slot][j] = f[j] * (seg_sin[j] * cy + seg_cos[j] * sy);
            mem->seen[slot] |= 1u << j;
        } else {
            mem->x[slot][j] = 0.0f;
            mem->y[slot][j] = 0.0f;
        }
    }
    mem->age[slot] = mem->seen[slot] ? 0.0f : INFINITY;
}

/* u -= max(0, u.n - b) n; 1 when u moved */
static int project(float u[2], float nx, float ny, float b)
{
    float e = u[0] * nx + u[1] * ny - b;
    if (e > 0.0f) {
        u[0] -= e * nx;
        u[1] -= e * ny;
        return 1;
    }
    return 0;
}

static void shrink(const float u[2], float nx, float ny, float b, float *scale)
{
    float a = u[0] * nx + u[1] * ny;
    if (a > b + CATCHME_SAFETY_TOLERANCE) { /* a projection leaves u on a bound up to rounding */
        float s = (b + CATCHME_SAFETY_TOLERANCE) / a;
        if (s < *scale) *scale = s;
    }
}

/* The step's half-planes u . n <= b in mpc.safety.constraints' order (this
 * frame's points, virtual points, memory slot by slot): computed once a step
 * (each remembered point's normal and bound cost a square root, divisions
 * and the braking law), then every pass reads them. */
_Static_assert(__builtin_popcount(CATCHME_SAFETY_LOOKED) == CATCHME_SAFETY_LOOKED_COUNT,
               "CATCHME_SAFETY_LOOKED_COUNT is the number of bits of CATCHME_SAFETY_LOOKED");
static float tab_nx[CATCHME_SAFETY_TABLE], tab_ny[CATCHME_SAFETY_TABLE], tab_b[CATCHME_SAFETY_TABLE];

/* One sweep of cyclic projection over the table (the first n0 entries, then
 * nm from NSEG on), visiting at most *left entries (each visit counts it
 * down: mpc.safety.sweep); how many projections moved u. */
static int sweep(int n0, int nm, float u[2], int *left)
{
    int moved = 0;
    for (int i = 0; i < n0 && *left > 0; i++, (*left)--) moved += project(u, tab_nx[i], tab_ny[i], tab_b[i]);
    for (int i = NSEG; i < NSEG + nm && *left > 0; i++, (*left)--)
        moved += project(u, tab_nx[i], tab_ny[i], tab_b[i]);
    return moved;
}

/* The final scale over the whole table (no cap: every bound holds after it). */
static void final_scale(int n0, int nm, const float u[2], float *scale)
{
    for (int i = 0; i < n0; i++) shrink(u, tab_nx[i], tab_ny[i], tab_b[i], scale);
    for (int i = NSEG; i < NSEG + nm; i++) shrink(u, tab_nx[i], tab_ny[i], tab_b[i], scale);
}

/* mpc.safety.look_ahead: faster than blind_speed toward a segment unknown
 * now that nothing remembered covers, u becomes the nearest of: u slowed to
 * blind_speed, its projection onto the centre ray of the first known segment
 * on either side within a quarter turn (in that order on ties). 1 when u changed. */
static int look_ahead(const catchme_safety_config_t *cfg, const float f[NSEG], const uint8_t covered[NSEG],
                      float u[2])
{
    float speed = sqrtf(u[0] * u[0] + u[1] * u[1]), best0, best1, best_d;
    int j;
    if (!(speed > cfg->blind_speed)) return 0;
    j = segment_of(u[0], u[1]);
    if (finitef_(f[j]) || covered[j]) return 0;
    best0 = u[0] * (cfg->blind_speed / speed);
    best1 = u[1] * (cfg->blind_speed / speed);
    best_d = speed - cfg->blind_speed;
    for (int side = 1; side >= -1; side -= 2)
        for (int step = 1; step <= NSEG / 4; step++) {
            int k = ((j + side * step) % NSEG + NSEG) % NSEG;
            float a, c0, c1, d;
            if (!finitef_(f[k]) && !covered[k]) continue;
            a = u[0] * seg_cos[k] + u[1] * seg_sin[k];
            if (a > 0.0f) {
                c0 = a * seg_cos[k];
                c1 = a * seg_sin[k];
                d = sqrtf((u[0] - c0) * (u[0] - c0) + (u[1] - c1) * (u[1] - c1));
                if (d < best_d) {
                    best0 = c0;
                    best1 = c1;
                    best_d = d;
                }
            }
            break;
        }
    u[0] = best0;
    u[1] = best1;
    return 1;
}

int catchme_safety_command(const catchme_safety_config_t *cfg, const catchme_safety_memory_t *mem,
                           const float free[NSEG], float yaw, const float v_body[2], const float cmd_in[3],
                           float cmd_out[3])
{
    float c[3], f[NSEG], u[2], v[2], scale = 1.0f;
    uint8_t covered[NSEG];
    float cy, sy, speed, w, r_lim, reach2;
    int nk = frames_of(cfg), sweeps = cfg->sweeps < 1 ? 1 : (cfg->sweeps > 16 ? 16 : cfg->sweeps);
    int left = cfg->projections < 1 ? 1
               : (cfg->projections > CATCHME_SAFETY_MAX_PROJECTIONS ? CATCHME_SAFETY_MAX_PROJECTIONS : cfg->projections);
    int active = 0, moved = 1, n0 = 0, nm = 0;
    for (int i = 0; i < 3; i++) c[i] = finitef_(cmd_in[i]) ? cmd_in[i] : 0.0f;
    for (int i = 0; i < 2; i++) v[i] = finitef_(v_body[i]) ? clampf_(v_body[i], -5.0f, 5.0f) : 0.0f;
    if (!cfg->enabled) {
        for (int i = 0; i < 3; i++) cmd_out[i] = c[i];
        return 0;
    }
    if (!finitef_(yaw)) yaw = 0.0f;
    seg_trig(cfg);
    cy = cosf(yaw);
    sy = sinf(yaw);
    clean_free(cfg, free, f);
    /* A point at least reach away cannot bind: there the law allows more
     * than w = max(|u|, |v|), so the braking term is off and u . n <= |u| <=
     * b; projections never lengthen u. Such points stay out of the table
     * (their projections would not move u), with 1e-3 relative to spare for
     * rounding. */
    w = fmaxf(sqrtf(c[0] * c[0] + c[1] * c[1]), sqrtf(v[0] * v[0] + v[1] * v[1]));
    reach2 = 1.001f * (cfg->margin + w * cfg->reaction_time + w * w / (2.0f * cfg->brake_accel)) + 1e-4f;
    reach2 *= reach2;
    for (int j = 0; j < NSEG; j++) covered[j] = 0;
    for (int k = 0; k < nk; k++) { /* each remembered point's segment; those in reach into the table */
        if (!finitef_(mem->age[k])) continue;
        for (uint32_t bits = mem->seen[k] & LOOKED; bits != 0u; bits &= bits - 1u) {
            int j = __builtin_ctz(bits), seg;
            float mx = mem->x[k][j] - mem->sx[k], my = mem->y[k][j] - mem->sy[k];
            float bx = cy * mx + sy * my, by = -sy * mx + cy * my, d, nx, ny;
            seg = segment_of(bx, by);
            if (finitef_(f[seg])) continue; /* seen now: this frame's point outranks it */
            covered[seg] = 1;
            if (!(mx * mx + my * my < reach2)) continue;
            d = sqrtf(bx * bx + by * by);
            nx = bx / (d > 1e-9f ? d : 1e-9f);
            ny = by / (d > 1e-9f ? d : 1e-9f);
            tab_nx[NSEG + nm] = nx;
            tab_ny[NSEG + nm] = ny;
            tab_b[NSEG + nm] = bound(cfg, d, nx, ny, v);
            nm++;
        }
    }
    for (int j = 0; j < NSEG; j++) { /* this frame's points */
        if (!finitef_(f[j])) continue;
        tab_nx[n0] = seg_cos[j];
        tab_ny[n0] = seg_sin[j];
        tab_b[n0++] = bound(cfg, f[j], seg_cos[j], seg_sin[j], v);
    }
    for (int j = 0; j < NSEG; j++) { /* the virtual points of the unknown segments nothing remembered covers */
        if (finitef_(f[j]) || covered[j]) continue;
        tab_nx[n0] = seg_cos[j];
        tab_ny[n0] = seg_sin[j];
        tab_b[n0++] = bound(cfg, cfg->blind_free, seg_cos[j], seg_sin[j], v);
    }
    u[0] = c[0];
    u[1] = c[1];
    /* a whole sweep that moves nothing leaves u on the safe side of every
     * bound: the further sweeps and the final scaling would change nothing
     * either. The sweeps visit at most `left` entries in all (the cap on the
     * work); one the cap cut short proves nothing, so the scaling follows. */
    for (int s = 0; s < sweeps && moved && left > 0; s++) moved = sweep(n0, nm, u, &left);
    if (left == 0) moved = 1;
    if (look_ahead(cfg, f, covered, u)) moved = 1; /* then out of the blind wedges at speed */
    if (moved) final_scale(n0, nm, u, &scale);
    u[0] *= scale;
    u[1] *= scale;
    speed = sqrtf(u[0] * u[0] + u[1] * u[1]);
    w = clampf_((speed - cfg->yaw_slow_speed) / (cfg->yaw_fast_speed - cfg->yaw_slow_speed), 0.0f, 1.0f);
    r_lim = cfg->yaw_rate_max + w * (cfg->yaw_rate_fast - cfg->yaw_rate_max);
    cmd_out[0] = u[0];
    cmd_out[1] = u[1];
    cmd_out[2] = clampf_(c[2], -r_lim, r_lim);
    for (int i = 0; i < 3; i++) {
        if (!finitef_(cmd_out[i])) cmd_out[i] = 0.0f; /* never expected: every term above is finite */
        if (fabsf(cmd_out[i] - c[i]) > 1e-9f) active = 1;
    }
    return active;
}

#if defined(CATCHME_SAFETY_QP_BOUNDS) && CATCHME_SAFETY_QP_BOUNDS /* only with constraints.layer_rows */
/* mpc.safety.wedge_cuts, applied: the rows that cut the blind runs near want
 * (in segment j) get at most lim. */
static void wedge_cuts(const uint8_t blind[NSEG], int j, const float want[2], int near, float lim, float c[NSEG])
{
    int q = NSEG / 4;
    if (!blind[j]) {
        for (int side = 1; side >= -1; side -= 2)
            for (int step = 1; step <= NSEG; step++) { /* at most near */
                int k = ((j + side * step) % NSEG + NSEG) % NSEG;
                if (step > near) break;
                if (blind[k]) {
                    int m = (((k - side + side * q) % NSEG) + NSEG) % NSEG;
                    if (lim < c[m]) c[m] = lim;
                    break;
                }
            }
        return;
    }
    {
        int best_k = -1, best_side = 0;
        float best_a = 0.0f;
        for (int side = 1; side >= -1; side -= 2)
            for (int step = 1; step <= NSEG / 4; step++) {
                int k = ((j + side * step) % NSEG + NSEG) % NSEG;
                float a;
                if (blind[k]) continue;
                a = want[0] * seg_cos[k] + want[1] * seg_sin[k];
                if (best_k < 0 || a > best_a) {
                    best_a = a;
                    best_k = k;
                    best_side = side;
                }
                break;
            }
        if (best_k >= 0) {
            int m = (((best_k - best_side * q) % NSEG) + NSEG) % NSEG;
            if (lim < c[m]) c[m] = lim;
        }
    }
}

void catchme_safety_qp_bounds(const catchme_safety_config_t *cfg, const catchme_safety_memory_t *mem,
                              const float free[NSEG], float yaw, const float v_body[2], const float want[2],
                              float speed, float tighten, float cap, int near, float near_speed, float c[NSEG],
                              float *yaw_lim)
{
    float f[NSEG], v[2], wv[2], cy, sy, w, reach, sin_w, wy, sp;
    uint8_t covered[NSEG], blind[NSEG];
    int nk = frames_of(cfg), n_blind = 0;
    for (int j = 0; j < NSEG; j++) c[j] = cap;
    *yaw_lim = cfg->yaw_rate_max;
    if (!cfg->enabled) return;
    for (int i = 0; i < 2; i++) {
        v[i] = finitef_(v_body[i]) ? clampf_(v_body[i], -5.0f, 5.0f) : 0.0f;
        wv[i] = finitef_(want[i]) ? clampf_(want[i], -5.0f, 5.0f) : 0.0f;
    }
    if (!finitef_(yaw)) yaw = 0.0f;
    seg_trig(cfg);
    cy = cosf(yaw);
    sy = sinf(yaw);
    sin_w = edge_cos[NSEG / 4 - 1]; /* sin(w) = cos(pi/2 - w) */
    clean_free(cfg, free, f);
    for (int j = 0; j < NSEG; j++) covered[j] = 0;
    for (int k = 0; k < nk; k++) { /* covered: as catchme_safety_command */
        if (!finitef_(mem->age[k])) continue;
        for (uint32_t bits = mem->seen[k] & LOOKED; bits != 0u; bits &= bits - 1u) {
            int jj = __builtin_ctz(bits);
            float mx = mem->x[k][jj] - mem->sx[k], my = mem->y[k][jj] - mem->sy[k];
            int seg = segment_of(cy * mx + sy * my, -sy * mx + cy * my);
            if (!finitef_(f[seg])) covered[seg] = 1;
        }
    }
    for (int j = 0; j < NSEG; j++) { /* this frame's and the virtual points: on the centre rays */
        float b;
        blind[j] = (uint8_t)(!finitef_(f[j]) && !covered[j]);
        n_blind += blind[j];
        if (!finitef_(f[j]) && covered[j]) continue;
        b = bound(cfg, finitef_(f[j]) ? f[j] : cfg->blind_free, seg_cos[j], seg_sin[j], v);
        if (b < c[j]) c[j] = b;
    }
    /* A remembered point beyond reach bounds no row below cap: there the law
     * allows more than w >= |v| (no braking term) and w >= cap / cos(w_seg)
     * >= cap (alpha + beta); 1e-3 relative to spare for rounding. */
    w = fmaxf(cap / edge_cos[1], sqrtf(v[0] * v[0] + v[1] * v[1]));
    reach = 1.001f * (cfg->margin + w * cfg->reaction_time + w * w / (2.0f * cfg->brake_accel)) + 1e-4f;
    for (int k = 0; k < nk; k++) {
        if (!finitef_(mem->age[k])) continue;
        for (uint32_t bits = mem->seen[k] & LOOKED; bits != 0u; bits &= bits - 1u) {
            int jj = __builtin_ctz(bits), seg, k0, k1;
            float mx = mem->x[k][jj] - mem->sx[k], my = mem->y[k][jj] - mem->sy[k];
            float bx = cy * mx + sy * my, by = -sy * mx + cy * my, d, nx, ny, b, ab;
            seg = segment_of(bx, by);
            if (finitef_(f[seg]) || mx * mx + my * my >= reach * reach) continue;
            d = sqrtf(bx * bx + by * by);
            nx = bx / (d > 1e-9f ? d : 1e-9f);
            ny = by / (d > 1e-9f ? d : 1e-9f);
            b = bound(cfg, d, nx, ny, v);
            k0 = seg_cos[seg] * ny - seg_sin[seg] * nx >= 0.0f ? seg : (seg + NSEG - 1) % NSEG;
            k1 = (k0 + 1) % NSEG;
            ab = ((nx * seg_sin[k1] - ny * seg_cos[k1]) + (seg_cos[k0] * ny - seg_sin[k0] * nx)) / sin_w;
            b = b / (ab > 1.0f ? ab : 1.0f);
            if (b < c[k0]) c[k0] = b;
            if (b < c[k1]) c[k1] = b;
        }
    }
    if (sqrtf(wv[0] * wv[0] + wv[1] * wv[1]) > near_speed * cfg->blind_speed && n_blind > 0 && n_blind < NSEG)
        wedge_cuts(blind, segment_of(wv[0], wv[1]), wv, near, cfg->blind_speed * sinf(0.5f * TWO_PI / (float)NSEG), c);
    for (int j = 0; j < NSEG; j++) c[j] = clampf_(c[j] - tighten, 0.0f, cap);
    sp = finitef_(speed) ? speed : 0.0f;
    wy = clampf_((sp - cfg->yaw_slow_speed) / (cfg->yaw_fast_speed - cfg->yaw_slow_speed), 0.0f, 1.0f);
    *yaw_lim = cfg->yaw_rate_max + wy * (cfg->yaw_rate_fast - cfg->yaw_rate_max);
}
#endif
