/* catchme_tof: the sensor task for the thesis's four VL53L5CX (catchme_tof.c). */
#ifndef CATCHME_TOF_H
#define CATCHME_TOF_H

/* Create the sensor task (static memory). Called once by the app task. */
void catchmeTofStart(void);

#endif
