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
    g->flew = 0;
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

uint32_t catchme_guard_blockers(const catchme_guard_in_t *in)
{
    uint32_t b = 0u;
    if (!in->armed) b |= CATCHME_BLK_DISARMED;
    if (in->frame_age_ms > CATCHME_STALE_MS) b |= CATCHME_BLK_FRAMES;
    if (!in->inputs_ok) b |= CATCHME_BLK_ESTIMATE;
    if (!in->positioning) b |= CATCHME_BLK_POSITIONING;
    if (!in->can_fly || in->tumbled) b |= CATCHME_BLK_SUPERVISOR;
    if (in->overridden) b |= CATCHME_BLK_PRIORITY;
    if (!in->hl_idle) b |= CATCHME_BLK_HIGHLEVEL;
    if (in->stop) b |= CATCHME_BLK_STOP;
    return b;
}

static catchme_sp_t stopped(catchme_guard_t *g, const catchme_guard_in_t *in)
{
    /* stop setpoints for a while (the controller cuts thrust), then silence */
    catchme_sp_t sp = {CATCHME_SP_NONE, 0u, 0.0f, 0.0f, 0.0f, 0.0f};
    if (in->now_ms - g->phase_ms < CATCHME_STOP_HOLD_MS) sp.kind = CATCHME_SP_STOP;
    g->flew = 0;
    return sp;
}

catchme_sp_t catchme_guard(catchme_guard_t *g, const catchme_guard_in_t *in)
{
    catchme_sp_t sp = {CATCHME_SP_HOVER, 0u, 0.0f, 0.0f, 0.0f, g->z_target};
    /* dt bounded so that a late wake-up never jumps the height ramp */
    float dt = (float)(in->now_ms - g->last_ms) * 0.001f;
    dt = clampf(dt, 0.0f, CATCHME_DT_MAX_S);
    g->last_ms = in->now_ms;
    const float height = clampf(in->height, CATCHME_MIN_HEIGHT, CATCHME_MAX_HEIGHT);
    const bool fresh = in->frame_age_ms <= CATCHME_STALE_MS;
    const bool flying = g->phase == CATCHME_PH_TAKEOFF || g->phase == CATCHME_PH_RUN
                        || g->phase == CATCHME_PH_HOLD || g->phase == CATCHME_PH_LAND;
    const bool supervisor_ok = in->can_fly && !in->tumbled;

    /* the transitions that leave any flying phase, strongest first */
    if (in->stop && g->phase != CATCHME_PH_STOPPED) enter(g, CATCHME_PH_STOPPED, in->now_ms);
    else if (flying && in->overridden) enter(g, CATCHME_PH_YIELDED, in->now_ms);
    else if (flying && !supervisor_ok) enter(g, CATCHME_PH_STOPPED, in->now_ms);
    else if (flying && g->phase != CATCHME_PH_LAND && (!in->armed || !in->inputs_ok || !in->positioning))
        enter(g, CATCHME_PH_LAND, in->now_ms);

    switch (g->phase) {
    case CATCHME_PH_IDLE:
        /* take off only when every condition holds (catchme_guard_blockers) */
        if (catchme_guard_blockers(in) == 0u) {
            g->z_target = clampf(in->z, 0.0f, height);
            enter(g, CATCHME_PH_TAKEOFF, in->now_ms);
            break;
        }
        sp.kind = CATCHME_SP_NONE;
        g->flew = 0;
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
            sp.flown = 1u;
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
            return stopped(g, in);
        }
        break;
    case CATCHME_PH_DONE:
        if (!in->armed) enter(g, CATCHME_PH_IDLE, in->now_ms);
        return stopped(g, in);
    case CATCHME_PH_STOPPED:
        if (!in->stop && !in->armed) enter(g, CATCHME_PH_IDLE, in->now_ms);
        return stopped(g, in);
    default: /* YIELDED */
        if (!in->armed) {
            enter(g, CATCHME_PH_IDLE, in->now_ms);
        } else if (!in->overridden && in->is_flying && catchme_guard_blockers(in) == 0u) {
            /* handed back in the air: take over from where the PC left the drone */
            g->z_target = clampf(in->z, CATCHME_MIN_HEIGHT, height);
            enter(g, CATCHME_PH_TAKEOFF, in->now_ms);
            break;
        }
        sp.kind = CATCHME_SP_NONE;
        g->flew = 0;
        return sp;
    }
    sp.z = g->z_target;
    g->flew = sp.flown;
    return sp;
}

int catchme_guard_step_reset(const catchme_guard_t *g, const catchme_guard_in_t *in)
{
    catchme_guard_t probe = *g;
    catchme_guard_in_t x = *in;
    x.vx = x.vy = x.yaw_rate = 0.0f; /* any finite command: would the step's fly? */
    const catchme_sp_t sp = catchme_guard(&probe, &x);
    const bool takeoff = probe.phase == CATCHME_PH_TAKEOFF && g->phase != CATCHME_PH_TAKEOFF;
    return takeoff || (sp.flown && !g->flew);
}
