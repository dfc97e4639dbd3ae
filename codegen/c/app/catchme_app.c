/*
 * catchme app: runs catchme_step at the frame rate and sends the hover
 * setpoint (body-frame vx, vy, yaw rate, absolute height) to the commander.
 * The task wakes on every frame set (catchmeFramesSubmit) and at the latest
 * one frame period after the last wake-up, so a setpoint goes out at least
 * every CATCHME_WAIT_MS (67 ms) while flying: far inside the supervisor's
 * 500 ms level-out and 2 s shutdown (supervisor.c COMMANDER_WDT_TIMEOUT_*).
 * Phases and stale-frame handling: catchme_guard.h. Before every step the
 * task tells it what was flown (catchme_set_flown: the estimator's velocity
 * and yaw rate, the command actually sent) and resets it at every take-off
 * and before its first command that flies after any mode in which it did not.
 */
#include <math.h>
#include <stdbool.h>
#include <stdint.h>
#include <string.h>

#include "app.h"
#include "FreeRTOS.h"
#include "task.h"
#include "commander.h"
#include "log.h"
#include "param.h"
#include "supervisor.h"
#include "crtp_commander_high_level.h"
#include "usec_time.h"

#include "catchme_app_config.h"
#include "catchme_frames.h"
#include "catchme_guard.h"
#include "catchme_step.h"
#if CATCHME_TOF
#include "catchme_tof.h"
#endif

/* Lowest priority: any setpoint from the PC (priority 2) takes over (an abort);
 * the PC hands back with commanderRelaxPriority (cflib: notify_setpoint_stop).
 * The high-level commander shares this priority: the app does not take off
 * while it runs (crtpCommanderHighLevelIsStopped). */
#define CATCHME_PRIORITY COMMANDER_PRIORITY_LOWEST

#if CATCHME_WAIT_MS >= 500
#error "setpoints must be closer than the supervisor's COMMANDER_WDT_TIMEOUT_STABILIZE (500 ms)"
#endif

static float inbox[4][8][8];     /* written by the sensor task */
static float work[4][8][8];      /* the step's copy */
static volatile uint32_t inboxTick;   /* the set's time stamp, ticks */
static volatile uint32_t inboxCount;  /* sets with a live sensor */
static TaskHandle_t appTask;

/* parameters */
static uint8_t armParam;
static uint8_t stopParam;
static uint8_t policyParam = 1;
static float heightParam = CATCHME_DEFAULT_HEIGHT;

/* log */
static float logVx, logVy, logYawRate, logZ;
static uint32_t logStatus;
static uint8_t logPhase;
static uint16_t logFrameAge;
static uint16_t logStepUs;
static uint16_t logStackFree;
static uint32_t logSteps;
static uint32_t logBlocked;
static uint8_t logLive;  /* the last set's live sensors */
static uint16_t logResets;
static float logBelief[3]; /* the step's belief: body vx, vy (m/s), yaw rate (rad/s) */

void catchmeFramesSubmitSet(const float frames[4][8][8], uint32_t stamp_ms, uint8_t live)
{
    if (!(live & 0x0Fu)) return;  /* no live sensor: not a frame set (stale -> HOLD -> LAND) */
    taskENTER_CRITICAL();
    memcpy(inbox, frames, sizeof(inbox));
    inboxTick = M2T(stamp_ms);
    inboxCount++;
    logLive = live;
    taskEXIT_CRITICAL();
    if (appTask) xTaskNotifyGive(appTask);
}

void catchmeFramesSubmit(const float frames[4][8][8])
{
    catchmeFramesSubmitSet(frames, T2M(xTaskGetTickCount()), 0x0Fu);
}

float catchmeZoneMetres(int16_t distance_mm, uint8_t target_status, uint8_t nb_target_detected)
{
    if (nb_target_detected == 0 || (target_status != 5 && target_status != 9)) return NAN;
    return (float)distance_mm / 1000.0f;
}

/* The positioning decks the firmware's velocity setpoints need (deck.bc* parameters). */
static const char *const positioningDecks[] = {"bcFlow2", "bcFlow", "bcLighthouse4", "bcLoco"};  /* bcDWM1000 = bcLoco */
#define NDECKS (sizeof(positioningDecks) / sizeof(positioningDecks[0]))

static bool positioningDeck(const paramVarId_t *ids)
{
    for (unsigned i = 0; i < NDECKS; i++)
        if (PARAM_VARID_IS_VALID(ids[i]) && paramGetUint(ids[i]) != 0u) return true;
    return false;
}

static void send(const catchme_sp_t *sp)
{
    setpoint_t s;
    memset(&s, 0, sizeof(s));  /* all modes modeDisable, thrust 0: the stop setpoint */
    if (sp->kind == CATCHME_SP_HOVER) {  /* as crtp_commander_generic.c hoverDecoder */
        s.mode.z = modeAbs;
        s.position.z = sp->z;
        s.mode.yaw = modeVelocity;
        s.attitudeRate.yaw = sp->yaw_rate_dps;
        s.mode.x = modeVelocity;
        s.mode.y = modeVelocity;
        s.velocity.x = sp->vx;
        s.velocity.y = sp->vy;
        s.velocity_body = true;
    }
    commanderSetSetpoint(&s, CATCHME_PRIORITY);
}

void appMain(void);  /* app.h declares it without a prototype (-Wmissing-prototypes) */

void appMain(void)
{
    static catchme_guard_t guard;
    const logVarId_t yawId = logGetVarId("stateEstimate", "yaw");  /* deg, CCW */
    const logVarId_t zId = logGetVarId("stateEstimate", "z");      /* m */
    const logVarId_t vxId = logGetVarId("stateEstimate", "vx");    /* m/s, world frame */
    const logVarId_t vyId = logGetVarId("stateEstimate", "vy");
    const logVarId_t rateId = logGetVarId("gyro", "z");            /* deg/s, CCW */
    const bool inputsOk = logVarIdIsValid(yawId) && logVarIdIsValid(zId) && logVarIdIsValid(vxId)
                          && logVarIdIsValid(vyId) && logVarIdIsValid(rateId);
    paramVarId_t deckIds[NDECKS];
    uint32_t seen = 0;
    catchme_cmd_t cmd = {0.0f, 0.0f, 0.0f, 0u};
    float sent[3] = {0.0f, 0.0f, 0.0f};  /* the command the last setpoint carried (body, rad/s) */

    for (unsigned i = 0; i < NDECKS; i++) deckIds[i] = paramGetVarId("deck", positioningDecks[i]);

    const uint32_t start = xTaskGetTickCount();  /* t counts from here: float32 steps <= 1 ms up to 2^14 s (4.5 h) */

    appTask = xTaskGetCurrentTaskHandle();
#if CATCHME_TOF
    catchmeTofStart();  /* the four VL53L5CX: frame sets through catchmeFramesSubmitSet */
#endif
    catchme_reset();
    catchme_guard_reset(&guard, T2M(xTaskGetTickCount()));
    for (;;) {
        ulTaskNotifyTake(pdTRUE, M2T(CATCHME_WAIT_MS));
        const uint32_t now = xTaskGetTickCount();
        const float yaw = inputsOk ? logGetFloat(yawId) * (3.14159265f / 180.0f) : NAN;
        const float z = inputsOk ? logGetFloat(zId) : NAN;
        const float vxw = inputsOk ? logGetFloat(vxId) : NAN, vyw = inputsOk ? logGetFloat(vyId) : NAN;
        const float rate = inputsOk ? logGetFloat(rateId) * (3.14159265f / 180.0f) : NAN;
        uint32_t count, tick;
        taskENTER_CRITICAL();
        count = inboxCount;
        tick = inboxTick;
        if (count != seen) memcpy(work, inbox, sizeof(work));
        taskEXIT_CRITICAL();
        const uint32_t age = count ? T2M(now - tick) : UINT32_MAX;  /* the newest frame set's */
        catchme_guard_in_t in = {
            .now_ms = T2M(now), .frame_age_ms = age, .armed = armParam != 0,
            .use_policy = policyParam != 0, .inputs_ok = inputsOk,
            .overridden = commanderGetActivePriority() > CATCHME_PRIORITY,
            .can_fly = supervisorCanFly(), .tumbled = supervisorIsTumbled(), .is_flying = supervisorIsFlying(),
            .positioning = positioningDeck(deckIds), .hl_idle = crtpCommanderHighLevelIsStopped(),
            .stop = stopParam != 0, .height = heightParam, .z = z, .vx = cmd.vx, .vy = cmd.vy,
            .yaw_rate = cmd.yaw_rate};
        if (catchme_guard_step_reset(&guard, &in)) {  /* take-off, or the first flown command */
            catchme_reset();
            cmd.vx = cmd.vy = cmd.yaw_rate = 0.0f;
            in.vx = in.vy = in.yaw_rate = 0.0f;
            logResets++;
        }
        if (count != seen) {  /* a new frame set: one step, told what was flown */
            seen = count;
            const float c = cosf(yaw), sn = sinf(yaw);
            const catchme_flown_t flown = {.vx = c * vxw + sn * vyw, .vy = -sn * vxw + c * vyw,  /* world -> body */
                                           .yaw_rate = rate, .sent = {sent[0], sent[1], sent[2]}};
            const uint64_t t0 = usecTimestamp();
            catchme_set_flown(&flown);
            cmd = catchme_step((const float (*)[8][8])work, yaw, (float)T2M(tick - start) * 0.001f);
            const uint64_t us = usecTimestamp() - t0;
            logStepUs = us > 0xffffu ? 0xffffu : (uint16_t)us;
            logSteps++;
            in.vx = cmd.vx;
            in.vy = cmd.vy;
            in.yaw_rate = cmd.yaw_rate;
        }
        logBlocked = catchme_guard_blockers(&in);
        const catchme_sp_t sp = catchme_guard(&guard, &in);
        if (sp.kind != CATCHME_SP_NONE) send(&sp);
        /* what flew until the next step: the hover setpoint's velocity, else nothing */
        sent[0] = sp.kind == CATCHME_SP_HOVER ? sp.vx : 0.0f;
        sent[1] = sp.kind == CATCHME_SP_HOVER ? sp.vy : 0.0f;
        sent[2] = sp.kind == CATCHME_SP_HOVER ? sp.yaw_rate_dps * (3.14159265f / 180.0f) : 0.0f;
        catchme_belief(logBelief);
        logVx = sp.vx;
        logVy = sp.vy;
        logYawRate = sp.yaw_rate_dps;
        logZ = sp.z;
        logStatus = cmd.status;
        logPhase = guard.phase;
        logFrameAge = age > 0xffffu ? 0xffffu : (uint16_t)age;
        logStackFree = (uint16_t)uxTaskGetStackHighWaterMark(NULL);
    }
}

/**
 * catchme: select and arm the escape policy (docs/onboard.md).
 */
PARAM_GROUP_START(catchme)
/** @brief 1: fly (take off to height, run, land on 0); 0: land and stay down */
PARAM_ADD(PARAM_UINT8, arm, &armParam)
/** @brief 1: stop at once (stop setpoint: motors off), whatever the phase; 0 and arm 0 to fly again */
PARAM_ADD(PARAM_UINT8, stop, &stopParam)
/** @brief 1: send the step's command; 0: hover in place (the step still runs) */
PARAM_ADD(PARAM_UINT8, policy, &policyParam)
/** @brief hover height [m], clamped to [CATCHME_MIN_HEIGHT, CATCHME_MAX_HEIGHT] */
PARAM_ADD(PARAM_FLOAT, height, &heightParam)
PARAM_GROUP_STOP(catchme)

/**
 * catchme: the decision, as sent to the commander.
 */
LOG_GROUP_START(catchme)
LOG_ADD(LOG_FLOAT, vx, &logVx)
LOG_ADD(LOG_FLOAT, vy, &logVy)
LOG_ADD(LOG_FLOAT, yawRate, &logYawRate)
LOG_ADD(LOG_FLOAT, z, &logZ)
LOG_ADD(LOG_UINT32, status, &logStatus)
LOG_ADD(LOG_UINT8, phase, &logPhase)
LOG_ADD(LOG_UINT16, frameAge, &logFrameAge)
LOG_ADD(LOG_UINT16, stepUs, &logStepUs)
LOG_ADD(LOG_UINT16, stackFree, &logStackFree)
LOG_ADD(LOG_UINT32, steps, &logSteps)
LOG_ADD(LOG_UINT32, blocked, &logBlocked)
LOG_ADD(LOG_UINT8, live, &logLive)
LOG_ADD(LOG_UINT16, resets, &logResets)
LOG_ADD(LOG_FLOAT, beliefVx, &logBelief[0])
LOG_ADD(LOG_FLOAT, beliefVy, &logBelief[1])
LOG_ADD(LOG_FLOAT, beliefYawRate, &logBelief[2])
LOG_GROUP_STOP(catchme)
