/*
 * catchme_guard: the app's flight phases, free of firmware calls so that the
 * host tests can drive it. One call per app-task wake-up; the result says
 * which setpoint the task sends (none, hover, or stop). The state diagram and
 * every transition: docs/onboard.md, "Phases".
 *
 * Phases: IDLE (silent) -> TAKEOFF (climb to the height) -> RUN (the step's
 * command, or hover when the policy parameter is 0) -> HOLD (hover in place:
 * frames older than CATCHME_STALE_MS) -> LAND (descend) -> DONE (motors
 * stopped; back to IDLE once disarmed). Disarming, a lost estimate or a lost
 * positioning deck in TAKEOFF, RUN or HOLD lands. YIELDED: a higher-priority
 * setpoint source (the PC) took over; the app is silent until the PC hands
 * back (priority relaxed), then takes over again if still armed and the
 * drone flies, or waits for disarming. STOPPED: catchme.stop, or the
 * supervisor no longer lets the drone fly (locked, crashed, tumbled, reset):
 * stop setpoints, then silence until stop and arm are both 0.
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
    CATCHME_PH_YIELDED = 6,
    CATCHME_PH_STOPPED = 7
};

enum { CATCHME_SP_NONE = 0, CATCHME_SP_HOVER = 1, CATCHME_SP_STOP = 2 };

/* What keeps the app from taking off (catchme_guard_blockers, log catchme.blocked). */
#define CATCHME_BLK_DISARMED 1u    /* catchme.arm is 0 */
#define CATCHME_BLK_FRAMES 2u      /* no fresh frame set with a live sensor */
#define CATCHME_BLK_ESTIMATE 4u    /* the stateEstimate/gyro log variables are missing */
#define CATCHME_BLK_POSITIONING 8u /* no positioning deck (Flow, Lighthouse, Loco) */
#define CATCHME_BLK_SUPERVISOR 16u /* supervisorCanFly() false, or tumbled */
#define CATCHME_BLK_PRIORITY 32u   /* another source holds a higher commander priority */
#define CATCHME_BLK_HIGHLEVEL 64u  /* the high-level commander is running (same priority) */
#define CATCHME_BLK_STOP 128u      /* catchme.stop is set */

typedef struct {
    uint32_t now_ms;       /* task time */
    uint32_t frame_age_ms; /* time since the last frame set with a live sensor (UINT32_MAX: never) */
    bool armed;            /* parameter catchme.arm */
    bool use_policy;       /* parameter catchme.policy != 0 */
    bool inputs_ok;        /* the estimator's log variables exist */
    bool overridden;       /* another source holds a higher commander priority */
    bool can_fly;          /* supervisorCanFly() */
    bool tumbled;          /* supervisorIsTumbled() */
    bool is_flying;        /* supervisorIsFlying() */
    bool positioning;      /* a positioning deck is present */
    bool hl_idle;          /* crtpCommanderHighLevelIsStopped() */
    bool stop;             /* parameter catchme.stop */
    float height;          /* m, parameter catchme.height (clamped here) */
    float z;               /* m, stateEstimate.z */
    float vx, vy, yaw_rate; /* the step's last command: m/s body frame, rad/s CCW */
} catchme_guard_in_t;

typedef struct {
    uint8_t kind;         /* CATCHME_SP_* */
    uint8_t flown;        /* 1: this setpoint carries the step's command */
    float vx, vy;         /* m/s, body frame */
    float yaw_rate_dps;   /* deg/s, CCW (the hover setpoint's attitudeRate.yaw) */
    float z;              /* m, absolute height (position.z) */
} catchme_sp_t;

typedef struct {
    uint8_t phase;
    uint8_t flew;         /* the last setpoint carried the step's command */
    float z_target;
    uint32_t last_ms;
    uint32_t phase_ms;    /* when the phase was entered */
} catchme_guard_t;

void catchme_guard_reset(catchme_guard_t *g, uint32_t now_ms);
catchme_sp_t catchme_guard(catchme_guard_t *g, const catchme_guard_in_t *in);

/* The CATCHME_BLK_* bits of the take-off conditions that do not hold now. */
uint32_t catchme_guard_blockers(const catchme_guard_in_t *in);

/* 1 when the step must be reset before this wake-up's step: the guard is about
 * to enter TAKEOFF, or the step's command is about to fly after a wake-up in
 * which it did not (a dry run, HOLD, the take-off, a PC takeover). Pure: it
 * runs the guard on a copy. */
int catchme_guard_step_reset(const catchme_guard_t *g, const catchme_guard_in_t *in);

#endif
