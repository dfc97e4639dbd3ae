/*
 * catchme_safety: the MPC's safety layer in C (mpc/safety.py, float32), the
 * same filter step by step: a braking-law bound on the velocity command
 * toward every obstacle point seen (this frame's per-segment free distances,
 * a memory of the last frames for the segments unknown now, a virtual point
 * for an unknown segment nothing remembered covers), cyclic projection, a
 * final scaling toward zero, and a speed-scheduled yaw-rate bound.
 * docs/mpc.md, section "Safety layer".
 *
 * No heap, no I/O, bounded loops (at most CATCHME_SAFETY_MAX_FRAMES x
 * CATCHME_SAFETY_LOOKED_COUNT remembered points, sweeps <= 16 visiting at most
 * `projections` half-planes in all, a final scaling over every one). The
 * half-planes are computed once a step into a static table
 * (CATCHME_SAFETY_TABLE entries of 12 B). Every constant is in the config struct,
 * filled from mpc.safety.SafetySettings.c_constants() (a generator writes
 * it; tests/test_mpc_safety.py fills it through ctypes): no number in here
 * is a tuning value.
 *
 * Frames: body frame x forward, y left, angles CCW; segment j looks at
 * seg_angle[j] (rad). free[j]: distance seen in segment j (m); +inf nothing
 * seen in range, NaN (or -inf) unknown (the blind wedges: mpc.safety.seen_free,
 * where the zones truly look). A command faster than blind_speed toward a
 * segment unknown now that nothing remembered covers is turned onto the
 * nearest known segment's ray or slowed (mpc.safety.look_ahead).
 */
#ifndef CATCHME_SAFETY_H
#define CATCHME_SAFETY_H

#include <stdint.h>

#define CATCHME_SAFETY_MAX_FRAMES 16 /* mpc.safety.MAX_FRAMES; the step's copy: SafetySettings.memory_frames */
/* The segment count (catchme.policy.avoidance.N_SEGMENTS) comes from Python:
 * codegen/step.py safety_header writes it in the step's copy, a direct build
 * passes -DCATCHME_SAFETY_SEGMENTS=... (tests/test_mpc_safety.py). */
#ifndef CATCHME_SAFETY_SEGMENTS
#error "CATCHME_SAFETY_SEGMENTS undefined: generate the header (codegen/step.py) or pass -D"
#endif
/* The segments a zone looks into (bit j: segment j; mpc.safety.LOOKED, from
 * catchme.policy.avoidance.COLUMN_SEGMENT) and their number: the memory keeps
 * only their points. Generated with the segment count, or passed with -D. */
#if !defined(CATCHME_SAFETY_LOOKED) || !defined(CATCHME_SAFETY_LOOKED_COUNT)
#error "CATCHME_SAFETY_LOOKED(_COUNT) undefined: generate the header (codegen/step.py) or pass -D"
#endif
#define CATCHME_SAFETY_TOLERANCE 1e-4f /* m/s, mpc.safety.TOLERANCE */
/* the command's per-step table of half-planes: this frame's and the virtual
 * points (at most one a segment), then the remembered points in reach */
#define CATCHME_SAFETY_TABLE (CATCHME_SAFETY_SEGMENTS + CATCHME_SAFETY_MAX_FRAMES * CATCHME_SAFETY_LOOKED_COUNT)
/* the most the projections cap may allow: 16 sweeps of that table */
#define CATCHME_SAFETY_MAX_PROJECTIONS (16 * CATCHME_SAFETY_TABLE)

typedef struct {
    int32_t enabled;        /* 0: pass the command through */
    int32_t memory_frames;  /* ring slots in use, 1..CATCHME_SAFETY_MAX_FRAMES */
    int32_t sweeps;         /* cyclic projection passes, 1..16 */
    int32_t projections;    /* half-planes the passes visit a step at most, 1..CATCHME_SAFETY_MAX_PROJECTIONS */
    float margin;           /* m kept from every point */
    float reaction_time;    /* s, latency + braking lag (T of the braking law) */
    float brake_accel;      /* m/s^2 (a of the braking law) */
    float range_cap;        /* m, +inf readings count as this */
    float blind_free;       /* m, virtual point of an uncovered unknown segment */
    float blind_speed;      /* m/s, fastest command toward an uncovered unknown segment */
    float memory_time;      /* s, older points are forgotten */
    float velocity_gain;    /* k of the braking term */
    float yaw_slow_speed;   /* m/s, below: yaw_rate_max */
    float yaw_fast_speed;   /* m/s, above: yaw_rate_fast */
    float yaw_rate_max;     /* rad/s */
    float yaw_rate_fast;    /* rad/s */
    float seg_angle[CATCHME_SAFETY_SEGMENTS];  /* rad, segment centres */
} catchme_safety_config_t;

/* Remembered points relative to the drone where they were seen, world axes
 * (m); per slot the drone's displacement since (m; a point is now x - sx,
 * y - sy from the drone), the slot's age in s (+inf: empty or forgotten) and
 * which of its CATCHME_SAFETY_SEGMENTS points were seen (bit j). A point's age is its slot's: the
 * Python's per-point ages (mpc.safety.SafetyMemory.age) are the slot's age
 * where seen, inf elsewhere. */
typedef struct {
    float x[CATCHME_SAFETY_MAX_FRAMES][CATCHME_SAFETY_SEGMENTS];
    float y[CATCHME_SAFETY_MAX_FRAMES][CATCHME_SAFETY_SEGMENTS];
    float sx[CATCHME_SAFETY_MAX_FRAMES];
    float sy[CATCHME_SAFETY_MAX_FRAMES];
    float age[CATCHME_SAFETY_MAX_FRAMES];
    uint32_t seen[CATCHME_SAFETY_MAX_FRAMES];
} catchme_safety_memory_t;

/* Empty the memory. */
void catchme_safety_reset(catchme_safety_memory_t *mem);

/* Age the memory by elapsed (s), shift it by the drone's displacement (m,
 * world axes), then store this frame's points (yaw: measured, rad). */
void catchme_safety_update(const catchme_safety_config_t *cfg, catchme_safety_memory_t *mem,
                           const float free[CATCHME_SAFETY_SEGMENTS], float yaw,
                           float shift_x, float shift_y, float elapsed);

/* The safe command (vx, vy m/s body frame; yaw rate rad/s) for cmd_in; the
 * memory must be updated with this frame first. v_body: the body-frame
 * velocity estimate (m/s) for the braking term. Returns 1 when the command
 * was changed, else 0. cmd_out is always finite. */
int catchme_safety_command(const catchme_safety_config_t *cfg, const catchme_safety_memory_t *mem,
                           const float free[CATCHME_SAFETY_SEGMENTS], float yaw, const float v_body[2],
                           const float cmd_in[3], float cmd_out[3]);

#if defined(CATCHME_SAFETY_QP_BOUNDS) && CATCHME_SAFETY_QP_BOUNDS
/* The layer's rules as bounds of the MPC's QP on its first command
 * (mpc.safety.qp_bounds): per segment direction j, c[j] bounds n_j . u
 * (m/s, in [0, cap]); *yaw_lim the |yaw rate| (rad/s) at planar speed
 * `speed`. want: the command the MPC is expected to ask for (body frame);
 * blind runs within `near` segments of it are cut when it is faster than
 * near_speed * blind_speed. The memory must be updated with this frame first. */
void catchme_safety_qp_bounds(const catchme_safety_config_t *cfg, const catchme_safety_memory_t *mem,
                              const float free[CATCHME_SAFETY_SEGMENTS], float yaw, const float v_body[2],
                              const float want[2], float speed, float tighten, float cap, int near,
                              float near_speed, float c[CATCHME_SAFETY_SEGMENTS], float *yaw_lim);
#endif /* CATCHME_SAFETY_QP_BOUNDS: only with constraints.layer_rows */

#endif
