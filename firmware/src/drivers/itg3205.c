/* ITG-3205: WHO_AM_I 0x00 bits 6:1 = 110100 (0x68 with AD0 low); masked
 * with 0x7E as robust drivers do. Init as the CircuitPython SEN0140 port:
 * PWR_MGM 0x3E = 0x80 (H_RESET), wait, PWR_MGM = 0x01 (PLL, X gyro),
 * DLPF_FS 0x16 = 0x1B (FS_SEL 3 = ±2000 °/s, DLPF 42 Hz, 1 kHz internal),
 * SMPLRT_DIV 0x15 = 9 (100 Hz). Data 0x1B..0x22 TEMP X Y Z, high byte first,
 * one eight-byte burst. */
#include "drivers/itg3205.h"
#include "drivers/fault.h"
#include "hal/timer.h"
#include "hal/twi.h"

uint8_t itg3205_init(uint8_t *whoami)
{
    *whoami = 0;
    twi_result_t r = twi_read_regs(ITG3205_ADDR, 0x00, whoami, 1);
    if (r != TWI_OK) {
        *whoami = 0;
        return twi_fault(r);
    }
    if ((*whoami & 0x7E) != 0x68)
        return PODA_FAULT_INVALID;
    if ((r = twi_write_reg(ITG3205_ADDR, 0x3E, 0x80)) != TWI_OK)
        return twi_fault(r);
    idle_ms(20);
    if ((r = twi_write_reg(ITG3205_ADDR, 0x3E, 0x01)) == TWI_OK && (r = twi_write_reg(ITG3205_ADDR, 0x16, 0x1B)) == TWI_OK)
        r = twi_write_reg(ITG3205_ADDR, 0x15, 9);
    return twi_fault(r);
}

uint8_t itg3205_read(int16_t *temp, int16_t xyz[3], uint8_t *fresh)
{
    uint8_t b[9];
    twi_result_t r = twi_read_regs(ITG3205_ADDR, 0x1A, b, 9);
    if (r != TWI_OK)
        return twi_fault(r);
    *fresh = b[0] & 0x01; /* INT_STATUS RAW_DATA_RDY */
    *temp = (int16_t)(((uint16_t)b[1] << 8) | b[2]);
    uint8_t f = 0;
    for (uint8_t i = 0; i < 3; i++) {
        xyz[i] = (int16_t)(((uint16_t)b[3 + 2 * i] << 8) | b[4 + 2 * i]);
        if (xyz[i] == INT16_MAX || xyz[i] == INT16_MIN)
            f = PODA_FAULT_RANGE;
    }
    return f;
}

uint8_t itg3205_ready(uint8_t *set)
{
    uint8_t b = 0;
    twi_result_t r = twi_read_regs(ITG3205_ADDR, 0x1A, &b, 1);
    *set = b & 0x01; /* INT_STATUS RAW_DATA_RDY */
    return twi_fault(r);
}
