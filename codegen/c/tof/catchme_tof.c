/*
 * catchme_tof: the sensor task for the thesis's four VL53L5CX on ST's ULD
 * (vl53l5cx_api.c, fetched at build time: codegen/uld.py), set up as the
 * thesis app sets them (shared/reference/thesis-code/c-app/test_tof.c):
 *   - on the deck bus (I2C1_DEV); each sensor's LPn on pin d of the deck's I2C
 *     GPIO expander (pins 0-3; configured as outputs, all low at start), the
 *     sensors started one at a time: pin d high, vl53l5cx_init at ST's default
 *     address 0x52, then moved to 0x58 + 2 d (the thesis's TOF_I2C_ADDR 0x56 +
 *     2 + 2 d; 8-bit addresses, as the ULD takes them);
 *   - 8x8 resolution, 15 Hz, closest target first, continuous ranging;
 *   - polled every CATCHME_TOF_POLL_MS (vl53l5cx_check_data_ready, then
 *     vl53l5cx_get_ranging_data);
 *   - device d's data is catchme's sensor CATCHME_TOF_SLOT_SENSOR[d]: the
 *     thesis app stores device 0 as FrontDistance, 1 Back, 2 Left, 3 Right
 *     (docs/perception.md, "sensor slots").
 * A sensor that fails to start is put back in low power (its LPn low, off the
 * bus) and stays blind; a failed read makes it blind until its next frame
 * (catchme_tofset.h). The frames go to the app as frame sets with their time
 * stamp and live-sensor mask (catchmeFramesSubmitSet).
 */
#include <stdbool.h>
#include <stdint.h>

#include "FreeRTOS.h"
#include "task.h"
#include "i2cdev.h"
#include "log.h"
#include "static_mem.h"

#include "vl53l5cx_api.h"

#include "catchme_app_config.h"
#include "catchme_frames.h"
#include "catchme_tof.h"
#include "catchme_tofset.h"

/* The deck's GPIO expander (a PCA9534-type port: input 0, output 1, polarity 2, configuration 3) */
#define EXP_OUTPUT 0x01u
#define EXP_POLARITY 0x02u
#define EXP_CONFIG 0x03u

static VL53L5CX_Configuration dev[CATCHME_TOF_SENSORS];
static VL53L5CX_ResultsData results;
static catchme_tofasm_t assembler;
static catchme_tofset_t frameSet;
static const uint8_t slotSensor[CATCHME_TOF_SENSORS] = CATCHME_TOF_SLOT_SENSOR;
static uint8_t expanderOut;

/* log */
static uint8_t logStarted, logLive;
static uint8_t logNear[CATCHME_TOF_SENSORS]; /* per sensor: the nearest valid zone, row * 8 + col (255: none) */
static float logNearM[CATCHME_TOF_SENSORS];  /* its range, m */
static uint32_t logSets, logErrors, logFrames;

STATIC_MEM_TASK_ALLOC(catchmeTof, CATCHME_TOF_STACK_WORDS);

static bool expanderPin(uint8_t pin, bool high)
{
    expanderOut = high ? (uint8_t)(expanderOut | (1u << pin)) : (uint8_t)(expanderOut & ~(1u << pin));
    return i2cdevWriteByte(I2C1_DEV, CATCHME_TOF_EXPANDER_ADDR, EXP_OUTPUT, expanderOut);
}

static uint8_t startSensor(uint8_t d)
{
    VL53L5CX_Configuration *p = &dev[d];
    uint8_t st = 0u;
    p->platform.address = VL53L5CX_DEFAULT_I2C_ADDRESS;
    st |= vl53l5cx_init(p);
    if (st) return st;
    st |= vl53l5cx_set_i2c_address(p, (uint16_t)(CATCHME_TOF_ADDR_BASE + 2u * d));
    st |= vl53l5cx_set_resolution(p, VL53L5CX_RESOLUTION_8X8);
    st |= vl53l5cx_set_ranging_frequency_hz(p, CATCHME_TOF_RATE_HZ);
    st |= vl53l5cx_set_target_order(p, VL53L5CX_TARGET_ORDER_CLOSEST);
    st |= vl53l5cx_set_ranging_mode(p, VL53L5CX_RANGING_MODE_CONTINUOUS);
    st |= vl53l5cx_start_ranging(p);
    return st;
}

static void tofTask(void *param)
{
    (void)param;
    bool ok = i2cdevWriteByte(I2C1_DEV, CATCHME_TOF_EXPANDER_ADDR, EXP_CONFIG, 0x00u)  /* all outputs */
              && i2cdevWriteByte(I2C1_DEV, CATCHME_TOF_EXPANDER_ADDR, EXP_POLARITY, 0x00u);
    expanderOut = 0u;  /* every LPn low: every sensor off the bus */
    ok = ok && i2cdevWriteByte(I2C1_DEV, CATCHME_TOF_EXPANDER_ADDR, EXP_OUTPUT, expanderOut);
    for (uint8_t d = 0; ok && d < CATCHME_TOF_SENSORS; d++) {
        if (expanderPin(d, true) && startSensor(d) == 0u) logStarted |= (uint8_t)(1u << d);
        else expanderPin(d, false);  /* still at 0x52, or dead: keep it off the bus */
    }
    uint8_t started = 0u;  /* in catchme's sensor order */
    for (uint8_t d = 0; d < CATCHME_TOF_SENSORS; d++)
        if (logStarted >> d & 1u) started |= (uint8_t)(1u << slotSensor[d]);
    catchme_tofasm_reset(&assembler, started);
    for (;;) {
        vTaskDelay(M2T(CATCHME_TOF_POLL_MS));
        for (uint8_t d = 0; d < CATCHME_TOF_SENSORS; d++) {
            if (!(logStarted >> d & 1u)) continue;
            uint8_t ready = 0u;
            const int s = slotSensor[d];
            if (vl53l5cx_check_data_ready(&dev[d], &ready) != 0u) {
                catchme_tofasm_error(&assembler, s);
                logErrors++;
            } else if (ready) {
                if (vl53l5cx_get_ranging_data(&dev[d], &results) != 0u) {
                    catchme_tofasm_error(&assembler, s);
                    logErrors++;
                } else {
                    catchme_tofasm_frame(&assembler, s, T2M(xTaskGetTickCount()), results.distance_mm,
                                         results.target_status, results.nb_target_detected);
                    logFrames++;
                }
            }
        }
        const uint32_t now = T2M(xTaskGetTickCount());
        if (catchme_tofasm_poll(&assembler, now, &frameSet)) {
            catchmeFramesSubmitSet((const float (*)[8][8])frameSet.m, frameSet.stamp_ms, frameSet.live);
            logSets++;
            for (int s = 0; s < CATCHME_TOF_SENSORS; s++)
                logNear[s] = catchme_tofset_nearest(&frameSet, s, &logNearM[s]);
        }
        logLive = catchme_tofasm_live(&assembler, now);
    }
}

void catchmeTofStart(void)
{
    STATIC_MEM_TASK_CREATE(catchmeTof, tofTask, "CATCHME-TOF", NULL, CATCHME_TOF_PRIORITY);
}

/**
 * catchmeTof: the four VL53L5CX (docs/onboard.md, "The sensor task").
 */
LOG_GROUP_START(catchmeTof)
LOG_ADD(LOG_UINT8, started, &logStarted)
LOG_ADD(LOG_UINT8, live, &logLive)
LOG_ADD(LOG_UINT32, sets, &logSets)
LOG_ADD(LOG_UINT32, frames, &logFrames)
LOG_ADD(LOG_UINT32, errors, &logErrors)
LOG_ADD(LOG_UINT8, near0, &logNear[0])
LOG_ADD(LOG_UINT8, near1, &logNear[1])
LOG_ADD(LOG_UINT8, near2, &logNear[2])
LOG_ADD(LOG_UINT8, near3, &logNear[3])
LOG_ADD(LOG_FLOAT, nearM0, &logNearM[0])
LOG_ADD(LOG_FLOAT, nearM1, &logNearM[1])
LOG_ADD(LOG_FLOAT, nearM2, &logNearM[2])
LOG_ADD(LOG_FLOAT, nearM3, &logNearM[3])
LOG_GROUP_STOP(catchmeTof)
