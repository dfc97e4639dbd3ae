/*
 * catchme_step: the whole policy step in C (perception + decision), float32,
 * static memory, bounded work, no heap, no I/O. Not reentrant: one instance.
 *
 * Perception: the thesis's heuristic as flown (HeuristicSettings.as_flown() in
 * policy/settings.py, stage by stage: clustering, features, gating, edge wall,
 * centre rule, range-queue detector, PoC histogram + smoothing, the
 * SEARCH/FOCUS machine). Back-end (CATCHME_BACKEND_MPC in the generated
 * config): 0, the heuristic's decision/regularisation/speed and focus PID;
 * 1, the MPC (catchme_mpc.c: mpc/policy.py MpcPolicy.step, the packing, the
 * generated cmqp solver, the heuristic decision's velocity as the fallback,
 * the safety layer catchme_safety.c). Every constant comes from the
 * generated catchme_config.h (and catchme_mpc_config.h; codegen/step.py),
 * written from the same settings objects the Python policies use.
 *
 * Frame layout: frames[sensor][row][col], metres.
 *   sensor: 0 front, 1 left, 2 back, 3 right (body yaws: catchme.policy.frames.SENSOR_ANGLES_DEG);
 *   row 0 is the top row, row 7 the bottom row;
 *   col 0 is the leftmost zone seen from the drone looking out through that sensor.
 * Invalid zone: NaN, +-inf, negative, or beyond the configured maximum range
 * (0 m is valid or not as CATCHME_ZERO_IS_VALID says). Pass NULL for an
 * all-invalid frame set (a missing sensor update).
 * yaw: the drone's yaw estimate, rad, counter-clockwise positive (non-finite:
 * the last good one is kept); any angle works, but pass it wrapped to
 * [-pi, pi) as the firmware's stateEstimate.yaw is (float32 resolves 2e-7 rad
 * there, 2e-6 rad at 20 rad). t: frame time, s (non-finite or not increasing:
 * the last one plus one frame period). t is float32: at 1000 s it resolves
 * 6e-5 s, 1e-3 of a 15 Hz frame period (the focus PID's dt); start it near 0.
 *
 * Output: body-frame velocity vx (forward), vy (left) in m/s and yaw_rate in
 * rad/s (CCW), always finite, |(vx, vy)| <= max speed, |yaw_rate| <= max yaw
 * rate; status is an OR of the CATCHME_ST_* bits below (the MPC back-end
 * adds 64: the solve failed and the fallback flew; 128: the safety layer
 * changed the command; bits 16-21: the solver's cmqp status).
 */
#ifndef CATCHME_STEP_H
#define CATCHME_STEP_H

#include <stdint.h>

typedef struct {
    float vx;        /* m/s, body frame, forward */
    float vy;        /* m/s, body frame, left */
    float yaw_rate;  /* rad/s, CCW */
    uint32_t status; /* OR of CATCHME_ST_* */
} catchme_cmd_t;

#define CATCHME_ST_FOCUS 1u        /* the machine is in FOCUS (else SEARCH) */
#define CATCHME_ST_DETECTED 2u     /* this step switched SEARCH -> FOCUS */
#define CATCHME_ST_AVOIDING 4u     /* the decision commands a translation away */
#define CATCHME_ST_INPUT_FIXED 8u  /* yaw or t was replaced (non-finite or not increasing) */
#define CATCHME_ST_NO_FRAMES 16u   /* frames was NULL or every zone was invalid */
#define CATCHME_ST_OUTPUT_FIXED 32u /* a non-finite command was replaced by hover (never expected) */
/* Bits 8-10: the moving-object sensor + 1 (0: none; 1 front ... 4 right). */
#define CATCHME_ST_SENSOR_SHIFT 8
#define CATCHME_ST_SENSOR(status) ((int)(((status) >> CATCHME_ST_SENSOR_SHIFT) & 7u) - 1)

/* What was flown since the last step, from the state estimator (docs/onboard.md,
 * "What the step is told"): the drone's velocity and yaw rate, and the command
 * the app actually sent (zero while taking off, holding, landing, in a dry run
 * or on the ground). */
typedef struct {
    float vx, vy;    /* m/s, body frame (stateEstimate.vx/vy rotated by -yaw) */
    float yaw_rate;  /* rad/s, CCW (gyro.z) */
    float sent[3];   /* the command sent: vx, vy (m/s, body frame), yaw rate (rad/s, CCW) */
} catchme_flown_t;

/* Forget all state (SEARCH, empty queues, PID at zero). Call before the first
 * step, at every take-off, and before the first step whose command flies after
 * any mode in which it did not (the app does: catchme_guard_step_reset). */
void catchme_reset(void);

/* Begin in FOCUS on sensor (0 front .. 3 right), as a detection would, for a
 * flight whose detection happened before it starts (after catchme_reset).
 * Returns 0 (nothing changed) for a sensor outside 0-3 or the avoid-only
 * variant, which never leaves SEARCH. */
int catchme_start_focus(int sensor);

/* Tell the next catchme_step what was flown (one step only; NULL, or not
 * called: the open-loop observer of the Python reference, which integrates the
 * step's own commands). A non-finite velocity or yaw rate: that step falls
 * back to the open-loop prediction and sets CATCHME_ST_INPUT_FIXED. The
 * heuristic back-end has no motion state: it ignores the velocities. */
void catchme_set_flown(const catchme_flown_t *flown);

/* The step's belief about its own motion after the last step: body vx, vy
 * (m/s) and yaw rate (rad/s). MPC back-end: its observer; heuristic: zeros. */
void catchme_belief(float out[3]);

/* One step at a new frame set (see above for the layout). */
catchme_cmd_t catchme_step(const float frames[4][8][8], float yaw, float t);

#endif
