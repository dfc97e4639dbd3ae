/*
 * platform.h: the platform layer ST's VL53L5CX ULD (vl53l5cx_api.c, fetched
 * at build time, never committed: codegen/uld.py) includes. Its contract is
 * the ULD's: a VL53L5CX_Platform holding the sensor's I2C address (8-bit, as
 * the ULD writes it) and the six functions below, implemented on the
 * firmware's i2cdev on the deck bus (catchme_tof_platform.c).
 *
 * Only the outputs the step needs are enabled (distance, target status, number
 * of targets): the others are switched off to shorten each I2C read of the
 * 8x8 results (the ULD's VL53L5CX_DISABLE_* options).
 */
#ifndef CATCHME_TOF_PLATFORM_H
#define CATCHME_TOF_PLATFORM_H

#include <stdint.h>
#include <string.h>

typedef struct {
    uint16_t address; /* 8-bit I2C address (the ULD's convention; i2cdev takes address >> 1) */
} VL53L5CX_Platform;

#define VL53L5CX_NB_TARGET_PER_ZONE 1U
#define VL53L5CX_DISABLE_AMBIENT_PER_SPAD
#define VL53L5CX_DISABLE_NB_SPADS_ENABLED
#define VL53L5CX_DISABLE_SIGNAL_PER_SPAD
#define VL53L5CX_DISABLE_RANGE_SIGMA_MM
#define VL53L5CX_DISABLE_REFLECTANCE_PERCENT
#define VL53L5CX_DISABLE_MOTION_INDICATOR

uint8_t VL53L5CX_RdByte(VL53L5CX_Platform *p_platform, uint16_t RegisterAdress, uint8_t *p_value);
uint8_t VL53L5CX_WrByte(VL53L5CX_Platform *p_platform, uint16_t RegisterAdress, uint8_t value);
uint8_t VL53L5CX_RdMulti(VL53L5CX_Platform *p_platform, uint16_t RegisterAdress, uint8_t *p_values, uint32_t size);
uint8_t VL53L5CX_WrMulti(VL53L5CX_Platform *p_platform, uint16_t RegisterAdress, uint8_t *p_values, uint32_t size);
void VL53L5CX_SwapBuffer(uint8_t *buffer, uint16_t size);
uint8_t VL53L5CX_WaitMs(VL53L5CX_Platform *p_platform, uint32_t TimeMs);

#endif
