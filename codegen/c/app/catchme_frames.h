/*
 * catchme_frames: where the four VL53L5CX frames come in. The app's sensor
 * task (catchme_tof.c, with --sensors thesis-deck) calls
 * catchmeFramesSubmitSet() once per frame set (catchme_tofset.h); a sensor
 * task of your own may call either function.
 *
 * Layout (as catchme_step.h): frames[sensor][row][col], metres, float32.
 *   sensor: 0 front, 1 left, 2 back, 3 right (body yaws: catchme.policy.frames.SENSOR_ANGLES_DEG);
 *   row 0 the top row, row 7 the bottom row;
 *   col 0 the leftmost zone seen from the drone looking out through that sensor.
 * Invalid zone: NaN (also +-inf, negative, or beyond the step's maximum range).
 * The as-flown conversion of one ST result zone is catchmeZoneMetres():
 * distance_mm / 1000 when target_status is 5 or 9 and a target was detected,
 * else NaN. ST's results are indexed by zone in the sensor's own orientation;
 * the map from ST's zone index to [row][col] depends on how each sensor is
 * mounted and is the integrator's (docs/onboard.md: the hand test).
 */
#ifndef CATCHME_FRAMES_H
#define CATCHME_FRAMES_H

#include <stdint.h>

/* Copy one frame set and wake the app task. Task context only (not an ISR).
 * stamp_ms: the set's time (task ms: T2M(xTaskGetTickCount()) when its newest
 * frame arrived); live: bit s set when sensor s's frame is in it (its zones are
 * NaN otherwise). A set with no live sensor counts as no frame set: the app's
 * stale-frames rule holds, then lands. The app's own sensor task
 * (catchme_tof.c) calls this. */
void catchmeFramesSubmitSet(const float frames[4][8][8], uint32_t stamp_ms, uint8_t live);

/* The same, stamped now, every sensor live: for a sensor task of your own. */
void catchmeFramesSubmit(const float frames[4][8][8]);

/* One ST result zone to metres (NaN: invalid), the thesis app's rule. */
float catchmeZoneMetres(int16_t distance_mm, uint8_t target_status, uint8_t nb_target_detected);

#endif
