/* ADXL345: DEVID 0x00 = 0xE5; DATA_FORMAT 0x31 = 0x0B (FULL_RES, ±16 g:
 * 3.9 mg/LSB in every range); BW_RATE 0x2C = 0x0A (100 Hz); POWER_CTL 0x2D =
 * 0x08 (Measure). Data 0x32..0x37 X0 X1 Y0 Y1 Z0 Z1, LSB first, read as one
 * six-byte burst so the axes come from one sample (SENSORS.md §3.5). */
#include "drivers/adxl345.h"
#include "drivers/fault.h"
#include "hal/twi.h"

uint8_t adxl345_init(uint8_t *devid)
{
    *devid = 0;
    twi_result_t r = twi_read_regs(ADXL345_ADDR, 0x00, devid, 1);
    if (r != TWI_OK) {
        *devid = 0;
        return twi_fault(r);
    }
    if (*devid != ADXL345_DEVID)
        return PODA_FAULT_INVALID;
    if ((r = twi_write_reg(ADXL345_ADDR, 0x31, 0x0B)) == TWI_OK && (r = twi_write_reg(ADXL345_ADDR, 0x2C, 0x0A)) == TWI_OK)
        r = twi_write_reg(ADXL345_ADDR, 0x2D, 0x08);
    return twi_fault(r);
}

uint8_t adxl345_read(int16_t xyz[3], uint8_t *fresh)
{
    uint8_t b[8];
    twi_result_t r = twi_read_regs(ADXL345_ADDR, 0x30, b, 8);
    if (r != TWI_OK)
        return twi_fault(r);
    *fresh = (b[0] & 0x80) != 0; /* INT_SOURCE DATA_READY; b[1] is DATA_FORMAT */
    uint8_t f = 0;
    for (uint8_t i = 0; i < 3; i++) {
        xyz[i] = (int16_t)((uint16_t)b[2 + 2 * i] | ((uint16_t)b[3 + 2 * i] << 8));
        if (xyz[i] >= ADXL345_FULL_SCALE || xyz[i] <= -ADXL345_FULL_SCALE - 1)
            f = PODA_FAULT_RANGE; /* 13-bit full resolution ends at -4096 and 4095 */
    }
    return f;
}

uint8_t adxl345_ready(uint8_t *set)
{
    uint8_t b = 0;
    twi_result_t r = twi_read_regs(ADXL345_ADDR, 0x30, &b, 1);
    *set = (b & 0x80) != 0; /* INT_SOURCE DATA_READY: reading it does not clear it */
    return twi_fault(r);
}

uint8_t adxl345_clear_ready(void)
{
    uint8_t z1;
    return twi_fault(twi_read_regs(ADXL345_ADDR, 0x37, &z1, 1));
}
