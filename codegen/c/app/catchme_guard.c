/* catchme_guard: see catchme_guard.h. Constants: catchme_app_config.h (generated). */
#include "catchme_guard.h"
#include "catchme_app_config.h"

#define RAD2DEG 57.29577951f

static void enter(catchme_guard_t *g, uint8_t phase, uint32_t now_ms)
{
    g->phase = phase;
    g->phase_ms = now_ms;
}

void catchme_guard_reset(catchme_guard_t *g, uint32_t now_ms)
{
    g->phase = CATCHME_PH_IDLE;
    g->z_target = 0.0f;
    g->last_ms = now_ms;
    g->phase_ms = now_ms;
}

static float clampf(float x, float lo, float hi)
{
    if (!(x >= lo)) return lo;  /* also NaN -> lo */
    return x > hi ? hi : x;
}

static bool is_finite(float x)
{
    return x - x == 0.0f;  /* false for NaN and +-inf */
}

catchme_sp_t catchme_guard(catchme_guard_t *g, const catchme_guard_in_t *in)
{
    catchme_sp_t sp = {CATCHME_SP_HOVER, 0.0f, 0.0f, 0.0f, g->z_target};
    /* dt bounded so that a late wake-up never jumps the height ramp */
    float dt = (float)(in->now_ms - g->last_ms) * 0.001f;
    dt = clampf(dt, 0.0f, CATCHME_DT_MAX_S);
    g->last_ms = in->now_ms;
    const float height = clampf(in->height, CATCHME_MIN_HEIGHT, CATCHME_MAX_HEIGHT);
    const bool fresh = in->frame_age_ms <= CATCHME_STALE_MS;
    const bool flying = g->phase == CATCHME_PH_TAKEOFF || g->phase == CATCHME_PH_RUN
                        || g->phase == CATCHME_PH_HOLD || g->phase == CATCHME_PH_LAND;

    if (flying && in->overridden) enter(g, CATCHME_PH_YIELDED, in->now_ms);
    else if (flying && g->phase != CATCHME_PH_LAND && (!in->armed || !in->inputs_ok))
        enter(g, CATCHME_PH_LAND, in->now_ms);

    switch (g->phase) {
    case CATCHME_PH_IDLE:
        /* take off only with fresh frames, valid estimates and nobody else in control */
        if (in->armed && in->inputs_ok && fresh && !in->overridden) {
            g->z_target = clampf(in->z, 0.0f, height);
            enter(g, CATCHME_PH_TAKEOFF, in->now_ms);
            break;
        }
        sp.kind = CATCHME_SP_NONE;
        return sp;
    case CATCHME_PH_TAKEOFF:
        g->z_target += CATCHME_CLIMB_SPEED * dt;
        if (g->z_target >= height) {
            g->z_target = height;
            enter(g, CATCHME_PH_RUN, in->now_ms);
        }
        break;
    case CATCHME_PH_RUN:
        g->z_target = height;  /* the height parameter may change in flight */
        if (!fresh) {
            enter(g, CATCHME_PH_HOLD, in->now_ms);
        } else if (in->use_policy && is_finite(in->vx) && is_finite(in->vy) && is_finite(in->yaw_rate)) {
            sp.vx = in->vx;
            sp.vy = in->vy;
            sp.yaw_rate_dps = in->yaw_rate * RAD2DEG;
        }
        break;
    case CATCHME_PH_HOLD:
        if (fresh) enter(g, CATCHME_PH_RUN, in->now_ms);
        else if (in->now_ms - g->phase_ms >= CATCHME_LAND_AFTER_MS) enter(g, CATCHME_PH_LAND, in->now_ms);
        break;
    case CATCHME_PH_LAND:
        g->z_target -= CATCHME_LAND_SPEED * dt;
        if (g->z_target < 0.0f) g->z_target = 0.0f;
        /* down when the estimate says so, or when the ramp has sat at 0 long enough */
        if ((g->z_target <= 0.0f && in->z <= CATCHME_LANDED_Z)
            || in->now_ms - g->phase_ms >= CATCHME_LAND_TIMEOUT_MS) {
            enter(g, CATCHME_PH_DONE, in->now_ms);
            sp.kind = CATCHME_SP_STOP;
            return sp;
        }
        break;
    case CATCHME_PH_DONE:
        if (!in->armed) enter(g, CATCHME_PH_IDLE, in->now_ms);
        /* stop setpoints for a while (the controller cuts thrust), then silence */
        sp.kind = in->now_ms - g->phase_ms < CATCHME_STOP_HOLD_MS ? CATCHME_SP_STOP : CATCHME_SP_NONE;
        return sp;
    default: /* YIELDED */
        if (!in->armed) enter(g, CATCHME_PH_IDLE, in->now_ms);
        sp.kind = CATCHME_SP_NONE;
        return sp;
    }
    sp.z = g->z_target;
    return sp;
}
