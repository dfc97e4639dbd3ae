/*
 * catchme_tofset: four VL53L5CX frames into one frame set for the step, free
 * of firmware calls (host-tested). The sensor task hands every sensor's frame
 * in as it arrives (ST's per-zone distance, target status and target count,
 * with the arrival time) and polls for a set.
 *
 * A set is due when every expected sensor has delivered a frame since the
 * last set, or CATCHME_TOF_CYCLE_MS after the first frame of the cycle; a
 * sensor is expected when it is live, or started and never heard from yet (at
 * boot). In a set:
 *   - a live sensor (a frame no older than CATCHME_TOF_STALE_MS) gives its
 *     zones: distance_mm / 1000 where a target was detected with status 5 or 9
 *     (the thesis app's rule, catchmeZoneMetres), NaN elsewhere (blind);
 *   - a sensor that stopped updating, failed its reads or never started is
 *     blind: all 64 zones NaN, never its old data;
 *   - the time stamp is that of the newest frame in the set; `live` has bit s
 *     set for each sensor whose frame is in it, `valid[s]` bit k for each
 *     zone k with a valid reading. No live sensor, or not one valid zone in
 *     the live ones (all-invalid frames: the floor is always in view in
 *     flight): no set (the app then holds and lands on its stale-frames rule).
 * Zone k of ST's results is row k / 8, column k % 8 of the sensor's frame:
 * the thesis deck's mounting, as its recordings show (docs/recordings.md,
 * "Zone order").
 */
#ifndef CATCHME_TOFSET_H
#define CATCHME_TOFSET_H

#include <stdint.h>

#define CATCHME_TOF_SENSORS 4
#define CATCHME_TOF_ZONES 64

typedef struct {
    float m[CATCHME_TOF_SENSORS][8][8];  /* metres, NaN blind: catchme_step's layout */
    uint64_t valid[CATCHME_TOF_SENSORS]; /* bit k: zone k holds a reading */
    uint32_t sensor_ms[CATCHME_TOF_SENSORS]; /* each sensor's newest frame time (0: never) */
    uint32_t stamp_ms;                   /* the newest frame in the set */
    uint8_t live;                        /* bit s: sensor s's frame is in the set */
} catchme_tofset_t;

typedef struct {
    float m[CATCHME_TOF_SENSORS][CATCHME_TOF_ZONES];
    uint64_t valid[CATCHME_TOF_SENSORS];
    uint32_t ms[CATCHME_TOF_SENSORS];
    uint32_t errors[CATCHME_TOF_SENSORS]; /* failed reads in a row */
    uint8_t has;      /* bit s: sensor s delivered a frame at some time */
    uint8_t pending;  /* bit s: sensor s delivered since the last set */
    uint8_t started;  /* bit s: sensor s was started (catchme_tofasm_reset) */
    uint8_t ever;     /* bit s: sensor s delivered a frame once */
    uint32_t cycle_ms; /* the first frame of the open cycle */
} catchme_tofasm_t;

/* started: bit s for each sensor (catchme's index) that started ranging. */
void catchme_tofasm_reset(catchme_tofasm_t *a, uint8_t started);

/* One sensor's frame (catchme's sensor index: 0 front, 1 left, 2 back, 3 right). */
void catchme_tofasm_frame(catchme_tofasm_t *a, int sensor, uint32_t now_ms, const int16_t distance_mm[64],
                          const uint8_t target_status[64], const uint8_t nb_target_detected[64]);

/* A failed read: the sensor's last frame is forgotten (blind from now). */
void catchme_tofasm_error(catchme_tofasm_t *a, int sensor);

/* 1 when a set is due now (written to *out), else 0. */
int catchme_tofasm_poll(catchme_tofasm_t *a, uint32_t now_ms, catchme_tofset_t *out);

/* The nearest valid zone of sensor s in a set: its index row * 8 + col, its
 * range in *metres; 255 and NaN when the sensor has none (the hand test's log). */
uint8_t catchme_tofset_nearest(const catchme_tofset_t *set, int sensor, float *metres);

/* Bit s: sensor s has a frame no older than CATCHME_TOF_STALE_MS. */
uint8_t catchme_tofasm_live(const catchme_tofasm_t *a, uint32_t now_ms);

#endif
