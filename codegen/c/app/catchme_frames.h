/*
 * catchme_frames: where the four VL53L5CX frames come in. The sensor driver
 * (ST's VL53L5CX ULD and its I2C glue) is not part of this app: the task that
 * reads the four sensors calls catchmeFramesSubmit() once per complete frame
 * set (all four sensors of one ranging cycle, catchme.policy.frames.FRAME_RATE).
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

/* Copy one frame set and wake the app task. Task context only (not an ISR). */
void catchmeFramesSubmit(const float frames[4][8][8]);

/* One ST result zone to metres (NaN: invalid), the thesis app's rule. */
float catchmeZoneMetres(int16_t distance_mm, uint8_t target_status, uint8_t nb_target_detected);

#endif
