/*
 * catchme_mpc: MpcPolicy.step after the perception (mpc/policy.py), with
 * mpc/packing.py's segment_closing, ttc_threat, escape_weights,
 * direction_free, object_terms and pack, in float32. Every constant is in
 * catchme_mpc_config.h (codegen/step.py, from an MpcSettings object).
 *
 * Bounded work: loops over the NSEG segments and the directions, the escape
 * spread (a compile-time count) and the solver's fixed iteration bound.
 */
#pragma GCC optimize("fp-contract=off") /* host and M4F round alike (catchme_step.c) */

#include <math.h>
#include <stddef.h>
#include <stdint.h>

#include "catchme_mpc.h"
#include "catchme_mpc_config.h"
#include "catchme_safety.h"
#include "cmqp.h"

#define NSEG CATCHME_MPC_NSEG /* polar PoC segments (catchme.policy.avoidance.N_SEGMENTS, generated) */
#define PI_F 3.14159265358979f
#define TWO_PI_F 6.28318530717959f

#if NSEG != CATCHME_SAFETY_SEGMENTS
#error "the safety layer's segment count differs from the MPC's (generated from other settings)"
#endif
#if CMQP_NP != CATCHME_MPC_NP
#error "the solver's parameter count differs from the packing's (generated from other settings)"
#endif

static struct {
    float v_world[2], r, cmd[3];
    int has_obj, obj_sensor;  /* the yaw reference filter: filtered world bearing */
    float obj_theta, obj_t, omega;
    int escape;               /* last escape segment, -1 none */
    float escape_yaw;
    int has_free_prev;
    float free_prev[NSEG], closing[NSEG];
    float want_world[2];      /* the last command before the safety layer, world axes */
} M;
static struct { /* catchme_mpc_set_flown: what was flown, for the next step only */
    int valid;
    float v[2], r, sent[3];
} F;
static float params[CATCHME_MPC_NP]; /* the last parameter vector (catchme_mpc_params) */
#if CATCHME_MPC_SAFETY
static catchme_safety_memory_t safety_mem; /* mpc.safety.SafetyLayer's memory */
#endif

const float *catchme_mpc_params(void) { return params; }

void catchme_mpc_reset(void)
{
    __builtin_memset(&M, 0, sizeof M); /* every field 0 (+0.0f is all-zero bits) but: */
    M.obj_sensor = -1;
    M.escape = -1;
    F.valid = 0;
    cmqp_reset();
#if CATCHME_MPC_SAFETY
    catchme_safety_reset(&safety_mem);
#endif
}

static float clip(float v, float lo, float hi) { return v < lo ? lo : v > hi ? hi : v; }

/* _finite: non-finite -> d, then clipped (inlined: a few instructions, called
 * some 80 times a step). */
static inline __attribute__((always_inline)) float fin(float v, float d, float lo, float hi)
{
    return clip(isfinite(v) ? v : d, lo, hi);
}

/* packing.wrap: [-pi, pi), Python's modulo. */
static float wrapf(float a)
{
    float r = fmodf(a + PI_F, TWO_PI_F);
    if (r < 0.0f)
        r += TWO_PI_F;
    return r - PI_F;
}

/* cos(SEGMENT_ANGLES[i] - SEGMENT_ANGLES[j]) */
static float cosdiff(int i, int j) { return catchme_mpc_seg_cosdiff[((i - j) % NSEG + NSEG) % NSEG]; }

int catchme_mpc_set_flown(const float v[2], float r, const float sent[3])
{
    int k;
    F.valid = isfinite(v[0]) && isfinite(v[1]) && isfinite(r);
    F.v[0] = v[0];
    F.v[1] = v[1];
    F.r = r;
    for (k = 0; k < 3; k++) /* what was sent is the QP's previous command in any case */
        F.sent[k] = isfinite(sent[k]) ? sent[k] : 0.0f;
    M.cmd[0] = F.sent[0];
    M.cmd[1] = F.sent[1];
    M.cmd[2] = F.sent[2];
    return F.valid;
}

void catchme_mpc_belief(float out[3])
{
    float cy = cosf(M.escape_yaw), sy = sinf(M.escape_yaw); /* the last step's yaw */
    out[0] = cy * M.v_world[0] + sy * M.v_world[1];
    out[1] = -sy * M.v_world[0] + cy * M.v_world[1];
    out[2] = M.r;
}

/* _observe: advance the open-loop estimate by the last command; body-frame v, r.
 * After catchme_mpc_set_flown with finite values: the estimator's velocity and
 * yaw rate instead (what was flown, not what the step asked for). */
static void observe(float yaw, float elapsed, float vb[2], float *r)
{
    if (F.valid) {
        float c = cosf(yaw), s = sinf(yaw);
        F.valid = 0;
        M.v_world[0] = c * F.v[0] - s * F.v[1]; /* body -> world: rotation by yaw */
        M.v_world[1] = s * F.v[0] + c * F.v[1];
        M.r = F.r;
        vb[0] = F.v[0];
        vb[1] = F.v[1];
        *r = M.r;
        return;
    }
    float a_v = expf(-elapsed / CATCHME_MPC_TAU_V), a_r = expf(-elapsed / CATCHME_MPC_TAU_YAW);
    float cy = cosf(yaw), sy = sinf(yaw);
    float uw0 = cy * M.cmd[0] - sy * M.cmd[1], uw1 = sy * M.cmd[0] + cy * M.cmd[1];
    M.v_world[0] = a_v * M.v_world[0] + (1.0f - a_v) * uw0;
    M.v_world[1] = a_v * M.v_world[1] + (1.0f - a_v) * uw1;
    M.r = a_r * M.r + (1.0f - a_r) * M.cmd[2];
    vb[0] = cy * M.v_world[0] + sy * M.v_world[1];
    vb[1] = -sy * M.v_world[0] + cy * M.v_world[1];
    *r = M.r;
}

/* _yaw_reference: returns view_on; *ref0, *ref_rate. */
static int yaw_reference(const catchme_percept_t *pc, float yaw, float t, float *ref0, float *ref_rate)
{
    float theta = 0.0f;
    *ref0 = 0.0f;
    if (CATCHME_MPC_AVOID) {
        *ref_rate = CATCHME_MPC_AVOID_YAW_RATE;
        return 0;
    }
    if (!pc->focus) {
        M.has_obj = 0;
        M.omega = 0.0f;
        *ref_rate = CATCHME_MPC_SEARCH_YAW_RATE;
        return 0;
    }
    if (M.has_obj)
        theta = M.obj_theta + M.omega * (t - M.obj_t);
    if (pc->tracked) {
        float meas = yaw + pc->bearing;
        if (!M.has_obj || M.obj_sensor != pc->sensor) {
            theta = meas;
            M.omega = 0.0f;
        } else {
            float e = wrapf(meas - theta), dt = t - M.obj_t;
            dt = dt > 1e-3f ? dt : 1e-3f;
            theta = theta + CATCHME_MPC_BEARING_ALPHA * e;
            M.omega = clip(M.omega + CATCHME_MPC_OMEGA_FILTER * e / dt, -CATCHME_MPC_OMEGA_MAX, CATCHME_MPC_OMEGA_MAX);
        }
        M.obj_sensor = pc->sensor;
    } else if (!M.has_obj) {
        *ref_rate = 0.0f;
        return 0;
    }
    M.has_obj = 1;
    M.obj_theta = wrapf(theta); /* wrapped: a circling person would take it where float32 resolves 2e-6 rad */
    M.obj_t = t;
    *ref0 = wrapf(theta - yaw - catchme_mpc_sensor_angle[M.obj_sensor]);
    *ref_rate = M.omega;
    return 1;
}

/* _previous_escape: the last escape segment in the current body frame, -1 none. */
static int previous_escape(float yaw)
{
    float a;
    int k;
    if (M.escape < 0)
        return -1;
    a = fmodf(catchme_mpc_seg_angle[M.escape] + M.escape_yaw - yaw, TWO_PI_F);
    if (a < 0.0f)
        a += TWO_PI_F;
    k = (int)floorf(a / (TWO_PI_F / (float)NSEG));
    return ((k % NSEG) + NSEG) % NSEG;
}

/* segment_closing, in place on M.closing. */
static void segment_closing(const float *f, const float vb[2], float elapsed)
{
    float v0 = fin(vb[0], 0.0f, -5.0f, 5.0f), v1 = fin(vb[1], 0.0f, -5.0f, 5.0f);
    int k;
    if (!(elapsed > 0.0f))
        return;
    for (k = 0; k < NSEG; k++) {
        float raw = 0.0f, along = catchme_mpc_seg_cos[k] * v0 + catchme_mpc_seg_sin[k] * v1;
        if (M.has_free_prev && isfinite(f[k]) && isfinite(M.free_prev[k]))
            raw = -(f[k] - M.free_prev[k]) / elapsed - along;
        if (!isfinite(raw))
            raw = 0.0f;
        raw = raw > 5.0f ? 0.0f : raw > 0.0f ? raw : 0.0f; /* a jump is something new in view */
        M.closing[k] = M.closing[k] + CATCHME_MPC_CLOSING_FILTER * (raw - M.closing[k]);
    }
}

/* ttc_threat */
static void ttc_threat(const float *f, const float vb[2], float out[NSEG])
{
    float v0 = fin(vb[0], 0.0f, -5.0f, 5.0f), v1 = fin(vb[1], 0.0f, -5.0f, 5.0f);
    int k;
    for (k = 0; k < NSEG; k++) {
        float c = M.closing[k], total = c, ttc;
        out[k] = 0.0f;
        if (!(CATCHME_MPC_TTC_HORIZON > 0.0f))
            continue;
        if (CATCHME_MPC_TTC_HEAD_ON) {
            float a = catchme_mpc_seg_cos[k] * v0 + catchme_mpc_seg_sin[k] * v1;
            total = c + (a > 0.0f ? a : 0.0f);
        }
        if (!(c > CATCHME_MPC_CLOSING_MIN) || !isfinite(f[k]))
            continue;
        ttc = (f[k] > 0.0f ? f[k] : 0.0f) / (total > 1e-6f ? total : 1e-6f);
        out[k] = clip(1.0f - ttc / CATCHME_MPC_TTC_HORIZON, 0.0f, 1.0f);
    }
}

static float ramp(float threat, float threshold)
{
    float r = (threat - threshold) / (1.0f - threshold);
    return r > 0.0f ? r : 0.0f;
}

/* escape_weights: w[NSEG]; returns the escape segment (-1: no threat). */
static int escape_weights(const float *smoothed, const float *free, int previous, const float *extra, float w[NSEG])
{
    float c[NSEG], moving[NSEG], score[NSEG], t_move = 0.0f, t_static = -HUGE_VALF, threat, strength, best;
    int mov[NSEG], tmp[NSEG], k, i, seg, opp, arg_move = 0, arg_threat = 0, a_threat, pursued;
    for (k = 0; k < NSEG; k++) {
        c[k] = fin(smoothed[k], 1.0f, 0.0f, 1.0f);
        i = (int)(fin(extra[k], 0.0f, 0.0f, 1.0f) > c[k]);
        c[k] = i ? fin(extra[k], 0.0f, 0.0f, 1.0f) : c[k];
        mov[k] = fin(M.closing[k], 0.0f, 0.0f, 5.0f) > CATCHME_MPC_CLOSING_MIN;
        w[k] = 0.0f;
    }
    for (i = 1; i <= CATCHME_MPC_ESC_SPREAD; i++) { /* mov | roll(mov, i) | roll(mov, -i), cumulative */
        for (k = 0; k < NSEG; k++)
            tmp[k] = mov[k] || mov[(k - i + NSEG) % NSEG] || mov[(k + i) % NSEG];
        for (k = 0; k < NSEG; k++)
            mov[k] = tmp[k];
    }
    for (k = 0; k < NSEG; k++) {
        moving[k] = catchme_mpc_seen[k] && mov[k] ? c[k] : 0.0f;
        t_move = moving[k] > t_move ? moving[k] : t_move;
        if (catchme_mpc_seen[k] && c[k] > t_static)
            t_static = c[k];
    }
    /* the tie rule (mpc.escape.first_best): the lowest segment within the tolerance of the best */
    for (k = NSEG - 1; k >= 0; k--) {
        if (moving[k] >= t_move - CATCHME_MPC_ESC_TIE)
            arg_move = k;
        if (catchme_mpc_seen[k] && c[k] >= t_static - CATCHME_MPC_ESC_TIE)
            arg_threat = k;
    }
    threat = t_move > t_static ? t_move : t_static;
    strength = ramp(t_move, CATCHME_MPC_ESC_THRESHOLD);
    best = CATCHME_MPC_ESC_STATIC_GAIN * ramp(t_static, CATCHME_MPC_ESC_STATIC_THRESHOLD);
    strength = best > strength ? best : strength;
    if (!(strength > 0.0f))
        return -1;
    pursued = t_move > CATCHME_MPC_ESC_THRESHOLD;
    a_threat = pursued && CATCHME_MPC_ESC_THREAT_MOVING ? arg_move : arg_threat;
    for (k = 0; k < NSEG; k++) {
        float f = isnan(free[k]) ? 0.0f : free[k], cl = cosdiff(k, a_threat);
        f = clip(f == HUGE_VALF ? CATCHME_MPC_RANGE_CAP : f, 0.0f, CATCHME_MPC_RANGE_CAP) / CATCHME_MPC_RANGE_CAP;
        score[k] = c[k] - CATCHME_MPC_ESC_FREE * f + CATCHME_MPC_ESC_LATERAL * cl * cl;
        if (pursued && CATCHME_MPC_ESC_CLOSING > 0.0f) {
            float cm = cosdiff(k, arg_move);
            score[k] = score[k] + CATCHME_MPC_ESC_CLOSING * t_move * (cm > 0.0f ? cm : 0.0f);
        }
    }
    if (previous >= 0) { /* hysteresis, void once the old direction is threatened */
        float hold = catchme_mpc_seen[previous] ? 1.0f - c[previous] : 1.0f - threat;
        if (pursued && CATCHME_MPC_ESC_CLOSING > 0.0f && cosdiff(previous, arg_move) >= CATCHME_MPC_COS_MOVING_SECTOR)
            hold = 0.0f;
        for (k = 0; k < NSEG; k++)
            score[k] = score[k] + CATCHME_MPC_ESC_TURN * hold * 0.5f * (1.0f - cosdiff(k, previous));
    }
    seg = 0;
    best = HUGE_VALF;
    for (k = 0; k < NSEG; k++)
        if (catchme_mpc_seen[k] && score[k] < best)
            best = score[k];
    for (k = NSEG - 1; k >= 0; k--)
        if (catchme_mpc_seen[k] && score[k] <= best + CATCHME_MPC_ESC_TIE)
            seg = k;
    opp = (seg + NSEG / 2) % NSEG;
    for (i = -(CATCHME_MPC_ESC_WIDTH / 2); i < CATCHME_MPC_ESC_WIDTH - CATCHME_MPC_ESC_WIDTH / 2; i++)
        w[((opp + i) % NSEG + NSEG) % NSEG] = strength;
    return seg;
}

/* direction_free, into p. */
static void direction_free(const float *free, float *p)
{
    float out[CATCHME_MPC_NDIR], seen[CATCHME_MPC_NDIR];
    int nan_dir[CATCHME_MPC_NDIR], d, j;
    for (d = 0; d < CATCHME_MPC_NDIR; d++) {
        int blind_all = 1, any = 0;
        float m = HUGE_VALF;
        for (j = 0; j < CATCHME_MPC_GROUP; j++) {
            int k = d * CATCHME_MPC_GROUP + j;
            float f = free[k];
            blind_all = blind_all && catchme_mpc_blind[k];
            if (f == HUGE_VALF)
                f = CATCHME_MPC_RANGE_CAP;
            if (!isfinite(f))
                continue;
            f = clip(f, 0.0f, CATCHME_MPC_RANGE_CAP) * catchme_mpc_proj_cos[k];
            any = 1;
            m = f < m ? f : m;
        }
        nan_dir[d] = blind_all || !any;
        out[d] = m;
        seen[d] = nan_dir[d] ? CATCHME_MPC_RANGE_CAP : m;
    }
    for (d = 0; d < CATCHME_MPC_NDIR; d++) {
        float a = seen[(d + CATCHME_MPC_NDIR - 1) % CATCHME_MPC_NDIR], b = seen[(d + 1) % CATCHME_MPC_NDIR];
        float nb = a < b ? a : b;
        p[d] = nan_dir[d] ? (CATCHME_MPC_BLIND_FREE < nb ? CATCHME_MPC_BLIND_FREE : nb) : out[d];
    }
}

/* object_terms, into margin and closing. */
static void object_terms(const catchme_percept_t *pc, const float vb[2], float *margin, float *closing)
{
    float vel0, vel1, bearing;
    int d;
    for (d = 0; d < CATCHME_MPC_NDIR; d++) {
        margin[d] = CATCHME_MPC_MARGIN;
        closing[d] = 0.0f;
    }
    if (!pc->tracked)
        return;
    vel0 = fin(pc->vel[0], 0.0f, -5.0f, 5.0f) + fin(vb[0], 0.0f, -5.0f, 5.0f);
    vel1 = fin(pc->vel[1], 0.0f, -5.0f, 5.0f) + fin(vb[1], 0.0f, -5.0f, 5.0f);
    bearing = atan2f(isfinite(pc->pos[1]) ? pc->pos[1] : 0.0f, isfinite(pc->pos[0]) ? pc->pos[0] : 0.0f);
    for (d = 0; d < CATCHME_MPC_NDIR; d++) {
        if (fabsf(wrapf(catchme_mpc_dir_angle[d] - bearing)) <= CATCHME_MPC_MOVING_SECTOR) {
            margin[d] = CATCHME_MPC_MARGIN_MOVING;
            closing[d] = clip(-(catchme_mpc_dir_cos[d] * vel0 + catchme_mpc_dir_sin[d] * vel1), 0.0f, 5.0f);
        }
    }
}

uint32_t catchme_mpc_step(const catchme_percept_t *pc, float yaw, float t, float elapsed, float out[3])
{
    static float x[CMQP_N], weights[NSEG], extra[NSEG], free[NSEG];
    float vb[2], r, ref0, ref_rate, vx, vy, wz, speed;
    int view_on, k, st, failed;
    uint32_t status = 0u;

    observe(yaw, elapsed, vb, &r);
    view_on = yaw_reference(pc, yaw, t, &ref0, &ref_rate);
    if (CATCHME_MPC_FOCUS) { /* yaw only: nothing to escape, no obstacle rows */
        for (k = 0; k < NSEG; k++) {
            free[k] = HUGE_VALF;
            weights[k] = 0.0f;
        }
        M.escape = -1;
    } else {
        for (k = 0; k < NSEG; k++)
            free[k] = pc->free[k];
        segment_closing(free, vb, elapsed);
        for (k = 0; k < NSEG; k++)
            M.free_prev[k] = free[k];
        M.has_free_prev = 1;
        ttc_threat(free, vb, extra);
        M.escape = escape_weights(pc->smoothed, free, previous_escape(yaw), extra, weights);
    }
    M.escape_yaw = yaw;

    /* pack */
    params[CATCHME_MPC_P_V] = fin(vb[0], 0.0f, -2.0f * CATCHME_MPC_MAX_SPEED, 2.0f * CATCHME_MPC_MAX_SPEED);
    params[CATCHME_MPC_P_V + 1] = fin(vb[1], 0.0f, -2.0f * CATCHME_MPC_MAX_SPEED, 2.0f * CATCHME_MPC_MAX_SPEED);
    params[CATCHME_MPC_P_R] = fin(r, 0.0f, -2.0f * CATCHME_MPC_MAX_YAW_RATE, 2.0f * CATCHME_MPC_MAX_YAW_RATE);
    params[CATCHME_MPC_P_UPREV] = fin(M.cmd[0], 0.0f, -CATCHME_MPC_MAX_SPEED, CATCHME_MPC_MAX_SPEED);
    params[CATCHME_MPC_P_UPREV + 1] = fin(M.cmd[1], 0.0f, -CATCHME_MPC_MAX_SPEED, CATCHME_MPC_MAX_SPEED);
    params[CATCHME_MPC_P_UPREV + 2] = fin(M.cmd[2], 0.0f, -CATCHME_MPC_MAX_YAW_RATE, CATCHME_MPC_MAX_YAW_RATE);
    for (k = 0; k < NSEG; k++)
        params[CATCHME_MPC_P_POC + k] = fin(weights[k], 0.0f, 0.0f, 1.0f);
    direction_free(free, params + CATCHME_MPC_P_FREE);
    object_terms(pc, vb, params + CATCHME_MPC_P_MARGIN, params + CATCHME_MPC_P_CLOSING);
    params[CATCHME_MPC_P_VIEW_ON] = view_on ? 1.0f : 0.0f;
    params[CATCHME_MPC_P_REF0] = wrapf(fin(ref0, 0.0f, -HUGE_VALF, HUGE_VALF));
    params[CATCHME_MPC_P_REF_RATE] = fin(ref_rate, 0.0f, -CATCHME_MPC_OMEGA_MAX, CATCHME_MPC_OMEGA_MAX);
#if CATCHME_MPC_SAFETY
    { /* the safety layer remembers this frame (SafetyLayer.remember) */
        float el = isfinite(elapsed) && elapsed > 0.0f ? elapsed : 0.0f;
        catchme_safety_update(&catchme_mpc_safety, &safety_mem, pc->seen_free, yaw, M.v_world[0] * el,
                              M.v_world[1] * el, el);
    }
#endif
#if CATCHME_MPC_SAFETY && CATCHME_MPC_LAYER_ROWS && !CATCHME_MPC_FOCUS
    { /* constraints.layer_rows: the layer's bounds are the QP's rows (focus: no translation, the layer idle) */
        float c[NSEG], yaw_lim, cy = cosf(yaw), sy = sinf(yaw), want[2], speed, su;
        want[0] = cy * M.want_world[0] + sy * M.want_world[1];
        want[1] = -sy * M.want_world[0] + cy * M.want_world[1];
        speed = sqrtf(want[0] * want[0] + want[1] * want[1]);
        su = sqrtf(M.cmd[0] * M.cmd[0] + M.cmd[1] * M.cmd[1]);
        speed = (speed > su ? speed : su) + CATCHME_MPC_LAYER_SPEED_MARGIN;
        catchme_safety_qp_bounds(&catchme_mpc_safety, &safety_mem, pc->seen_free, yaw, vb, want, speed,
                                 CATCHME_MPC_LAYER_TIGHTEN, CATCHME_MPC_VEL_BOUND_CAP, CATCHME_MPC_LAYER_NEAR,
                                 CATCHME_MPC_LAYER_NEAR_SPEED, c, &yaw_lim);
        for (k = 0; k < NSEG; k++)
            params[CATCHME_MPC_P_VEL_BOUND + k] = fin(c[k], CATCHME_MPC_VEL_BOUND_CAP, 0.0f, CATCHME_MPC_VEL_BOUND_CAP);
        params[CATCHME_MPC_P_YAW_LIM] = fin(yaw_lim, CATCHME_MPC_MAX_YAW_RATE, 0.0f, CATCHME_MPC_MAX_YAW_RATE);
    }
#elif CATCHME_MPC_LAYER_ROWS /* the rows without a layer, or in focus: at their caps */
    for (k = 0; k < NSEG; k++)
        params[CATCHME_MPC_P_VEL_BOUND + k] = CATCHME_MPC_VEL_BOUND_CAP;
    params[CATCHME_MPC_P_YAW_LIM] = CATCHME_MPC_MAX_YAW_RATE;
#endif /* no rows: the parameter vector stops before their entries (mpc.qp.n_params) */

    st = cmqp_solve_params(params, x);
    status |= ((uint32_t)st & 0x3Fu) << CATCHME_MPC_SOLVER_SHIFT;
    failed = (st & (CMQP_RESET | CMQP_NOT_OPTIMAL)) || !isfinite(x[0]) || !isfinite(x[1]) || !isfinite(x[2]);
    if (failed) { /* the heuristic decision's velocity, zero yaw rate */
        status |= CATCHME_MPC_FALLBACK;
        vx = pc->fallback_vx;
        vy = pc->fallback_vy;
        wz = 0.0f;
    } else {
        vx = x[0];
        vy = x[1];
        wz = x[2];
    }
    if (CATCHME_MPC_FOCUS)
        vx = vy = 0.0f;
    if (!isfinite(vx) || !isfinite(vy) || !isfinite(wz)) { /* MpcPolicy._bounded: hover */
        vx = vy = wz = 0.0f;
        status |= CATCHME_ST_OUTPUT_FIXED_MPC;
    }
    speed = sqrtf(vx * vx + vy * vy); /* the planar speed scaled to max_speed, direction kept */
    if (speed > CATCHME_MPC_MAX_SPEED) {
        vx = vx * CATCHME_MPC_MAX_SPEED / speed;
        vy = vy * CATCHME_MPC_MAX_SPEED / speed;
    }
    wz = clip(wz, -CATCHME_MPC_MAX_YAW_RATE, CATCHME_MPC_MAX_YAW_RATE);
    out[0] = vx;
    out[1] = vy;
    out[2] = wz;
#if CATCHME_MPC_LAYER_ROWS
    { /* the command before the layer, world axes: what the MPC is expected to ask for next */
        float cy = cosf(yaw), sy = sinf(yaw);
        M.want_world[0] = cy * vx - sy * vy;
        M.want_world[1] = sy * vx + cy * vy;
    }
#endif
#if CATCHME_MPC_SAFETY
    { /* SafetyLayer.command on the memory updated before the solve */
        float in[3];
        in[0] = vx;
        in[1] = vy;
        in[2] = wz;
        if (catchme_safety_command(&catchme_mpc_safety, &safety_mem, pc->seen_free, yaw, vb, in, out))
            status |= CATCHME_MPC_SAFETY_ACTIVE;
    }
#endif
    M.cmd[0] = out[0];
    M.cmd[1] = out[1];
    M.cmd[2] = out[2];
    return status;
}
