/* catchme_tofset: see catchme_tofset.h. Constants: catchme_app_config.h (generated). */
#include <math.h>
#include <stddef.h>

#include "catchme_app_config.h"
#include "catchme_tofset.h"

void catchme_tofasm_reset(catchme_tofasm_t *a, uint8_t started)
{
    for (int s = 0; s < CATCHME_TOF_SENSORS; s++) {
        for (int k = 0; k < CATCHME_TOF_ZONES; k++) a->m[s][k] = NAN;
        a->valid[s] = 0u;
        a->ms[s] = 0u;
        a->errors[s] = 0u;
    }
    a->has = 0u;
    a->pending = 0u;
    a->started = started;
    a->ever = 0u;
    a->cycle_ms = 0u;
}

void catchme_tofasm_frame(catchme_tofasm_t *a, int sensor, uint32_t now_ms, const int16_t distance_mm[64],
                          const uint8_t target_status[64], const uint8_t nb_target_detected[64])
{
    if (sensor < 0 || sensor >= CATCHME_TOF_SENSORS) return;
    uint64_t valid = 0u;
    for (int k = 0; k < CATCHME_TOF_ZONES; k++) {
        const int ok = nb_target_detected[k] > 0u && (target_status[k] == 5u || target_status[k] == 9u)
                       && distance_mm[k] >= 0;
        a->m[sensor][k] = ok ? (float)distance_mm[k] * 0.001f : NAN;
        if (ok) valid |= (uint64_t)1u << k;
    }
    a->valid[sensor] = valid;
    a->ms[sensor] = now_ms;
    a->errors[sensor] = 0u;
    if (!a->pending) a->cycle_ms = now_ms;
    a->has |= (uint8_t)(1u << sensor);
    a->ever |= (uint8_t)(1u << sensor);
    a->pending |= (uint8_t)(1u << sensor);
}

void catchme_tofasm_error(catchme_tofasm_t *a, int sensor)
{
    if (sensor < 0 || sensor >= CATCHME_TOF_SENSORS) return;
    a->errors[sensor]++;
    a->has &= (uint8_t)~(1u << sensor);
    a->pending &= (uint8_t)~(1u << sensor);
}

uint8_t catchme_tofasm_live(const catchme_tofasm_t *a, uint32_t now_ms)
{
    uint8_t live = 0u;
    for (int s = 0; s < CATCHME_TOF_SENSORS; s++)
        if ((a->has >> s & 1u) && now_ms - a->ms[s] <= CATCHME_TOF_STALE_MS) live |= (uint8_t)(1u << s);
    return live;
}

int catchme_tofasm_poll(catchme_tofasm_t *a, uint32_t now_ms, catchme_tofset_t *out)
{
    const uint8_t live = catchme_tofasm_live(a, now_ms);
    if (!a->pending || !(live & a->pending)) return 0;
    const uint8_t expected = (uint8_t)(live | (a->started & ~a->ever));
    const int complete = (expected & ~a->pending) == 0u;  /* every expected sensor delivered */
    if (!complete && now_ms - a->cycle_ms < CATCHME_TOF_CYCLE_MS) return 0;
    uint32_t stamp = 0u;
    for (int s = 0; s < CATCHME_TOF_SENSORS; s++) {
        const int in = live >> s & 1u;
        for (int k = 0; k < CATCHME_TOF_ZONES; k++) out->m[s][k / 8][k % 8] = in ? a->m[s][k] : NAN;
        out->valid[s] = in ? a->valid[s] : 0u;
        out->sensor_ms[s] = a->ms[s];
        if (in && (stamp == 0u || (int32_t)(a->ms[s] - stamp) > 0)) stamp = a->ms[s];
    }
    out->stamp_ms = stamp;
    out->live = live;
    a->pending = 0u;
    /* not one valid zone in four live sensors (the floor is in view when flying): not a frame set */
    return (out->valid[0] | out->valid[1] | out->valid[2] | out->valid[3]) != 0u;
}

uint8_t catchme_tofset_nearest(const catchme_tofset_t *set, int sensor, float *metres)
{
    uint8_t best = 255u;
    float d = NAN;
    if (sensor >= 0 && sensor < CATCHME_TOF_SENSORS)
        for (int k = 0; k < CATCHME_TOF_ZONES; k++)
            if ((set->valid[sensor] >> k & 1u) && !(set->m[sensor][k / 8][k % 8] >= d)) {
                d = set->m[sensor][k / 8][k % 8];
                best = (uint8_t)k;
            }
    *metres = d;
    return best;
}
