/* catchme_tof_platform: the VL53L5CX ULD's platform functions on the
 * firmware's i2cdev (deck bus I2C1_DEV). 0: success, 255: an I2C failure (the
 * ULD ORs the results into its status). */
#include <stdbool.h>
#include <stdint.h>

#include "FreeRTOS.h"
#include "task.h"
#include "i2cdev.h"

#include "platform.h"

#define CHUNK 0x8000u /* i2cdev's length is 16-bit: transfers above are split */

uint8_t VL53L5CX_RdByte(VL53L5CX_Platform *p, uint16_t reg, uint8_t *value)
{
    return i2cdevReadReg16(I2C1_DEV, (uint8_t)(p->address >> 1), reg, 1u, value) ? 0u : 255u;
}

uint8_t VL53L5CX_WrByte(VL53L5CX_Platform *p, uint16_t reg, uint8_t value)
{
    return i2cdevWriteReg16(I2C1_DEV, (uint8_t)(p->address >> 1), reg, 1u, &value) ? 0u : 255u;
}

uint8_t VL53L5CX_RdMulti(VL53L5CX_Platform *p, uint16_t reg, uint8_t *values, uint32_t size)
{
    uint32_t done = 0u;
    while (done < size) { /* bounded: size / CHUNK + 1 transfers */
        const uint32_t n = size - done > CHUNK ? CHUNK : size - done;
        if (!i2cdevReadReg16(I2C1_DEV, (uint8_t)(p->address >> 1), (uint16_t)(reg + done), (uint16_t)n,
                             values + done))
            return 255u;
        done += n;
    }
    return 0u;
}

uint8_t VL53L5CX_WrMulti(VL53L5CX_Platform *p, uint16_t reg, uint8_t *values, uint32_t size)
{
    uint32_t done = 0u;
    while (done < size) {
        const uint32_t n = size - done > CHUNK ? CHUNK : size - done;
        if (!i2cdevWriteReg16(I2C1_DEV, (uint8_t)(p->address >> 1), (uint16_t)(reg + done), (uint16_t)n,
                              values + done))
            return 255u;
        done += n;
    }
    return 0u;
}

/* The sensor sends 32-bit words big-endian; the M4 is little-endian. */
void VL53L5CX_SwapBuffer(uint8_t *buffer, uint16_t size)
{
    for (uint16_t i = 0; i + 3u < size; i = (uint16_t)(i + 4u)) {
        const uint8_t b0 = buffer[i], b1 = buffer[i + 1];
        buffer[i] = buffer[i + 3];
        buffer[i + 1] = buffer[i + 2];
        buffer[i + 2] = b1;
        buffer[i + 3] = b0;
    }
}

uint8_t VL53L5CX_WaitMs(VL53L5CX_Platform *p, uint32_t ms)
{
    (void)p;
    vTaskDelay(M2T(ms));
    return 0u;
}
