/*
 * catchme_guard: the app's flight phases, free of firmware calls so that the
 * host tests can drive it. One call per app-task wake-up; the result says
 * which setpoint the task sends (none, hover, or stop).
 *
 * Phases: IDLE (silent) -> TAKEOFF (climb to the height) -> RUN (the step's
 * command, or hover when the policy parameter is 0) -> HOLD (hover in place:
 * frames older than CATCHME_STALE_MS) -> LAND (descend) -> DONE (motors
 * stopped; back to IDLE once disarmed). Disarming in any flying phase lands.
 * YIELDED: a higher-priority setpoint source (the PC) took over; the app
 * stays silent until disarmed.
 */
#ifndef CATCHME_GUARD_H
#define CATCHME_GUARD_H

#include <stdbool.h>
#include <stdint.h>

enum {
    CATCHME_PH_IDLE = 0,
    CATCHME_PH_TAKEOFF = 1,
    CATCHME_PH_RUN = 2,
    CATCHME_PH_HOLD = 3,
    CATCHME_PH_LAND = 4,
    CATCHME_PH_DONE = 5,
    CATCHME_PH_YIELDED = 6
};

enum { CATCHME_SP_NONE = 0, CATCHME_SP_HOVER = 1, CATCHME_SP_STOP = 2 };

typedef struct {
    uint32_t now_ms;       /* task time */
    uint32_t frame_age_ms; /* time since the last frame set (UINT32_MAX: never) */
    bool armed;            /* parameter catchme.arm */
    bool use_policy;       /* parameter catchme.policy != 0 */
    bool inputs_ok;        /* the yaw and height log variables exist */
    bool overridden;       /* another source holds a higher commander priority */
    float height;          /* m, parameter catchme.height (clamped here) */
    float z;               /* m, stateEstimate.z */
    float vx, vy, yaw_rate; /* the step's last command: m/s body frame, rad/s CCW */
} catchme_guard_in_t;

typedef struct {
    uint8_t kind;         /* CATCHME_SP_* */
    float vx, vy;         /* m/s, body frame */
    float yaw_rate_dps;   /* deg/s, CCW (the hover setpoint's attitudeRate.yaw) */
    float z;              /* m, absolute height (position.z) */
} catchme_sp_t;

typedef struct {
    uint8_t phase;
    float z_target;
    uint32_t last_ms;
    uint32_t phase_ms;    /* when the phase was entered */
} catchme_guard_t;

void catchme_guard_reset(catchme_guard_t *g, uint32_t now_ms);
catchme_sp_t catchme_guard(catchme_guard_t *g, const catchme_guard_in_t *in);

#endif
