/* ITG-3205: WHO_AM_I 0x00 bits 6:1 = 110100 (0x68 with AD0 low); masked
 * with 0x7E as robust drivers do. Init as the CircuitPython SEN0140 port:
 * PWR_MGM 0x3E = 0x80 (H_RESET), wait, PWR_MGM = 0x01 (PLL, X gyro),
 * DLPF_FS 0x16 = 0x1B (FS_SEL 3 = ±2000 °/s, DLPF 42 Hz, 1 kHz internal),
 * SMPLRT_DIV 0x15 = 9 (100 Hz). Data 0x1B..0x22 TEMP X Y Z, high byte first,
 * one eight-byte burst. */
#include "drivers/itg3205.h"
#include "hal/timer.h"
#include "hal/twi.h"

uint8_t itg3205_init(uint8_t *whoami)
{
    *whoami = 0;
    if (twi_read_regs(ITG3205_ADDR, 0x00, whoami, 1) != TWI_OK) {
        *whoami = 0;
        return 0;
    }
    if ((*whoami & 0x7E) != 0x68)
        return 0;
    if (twi_write_reg(ITG3205_ADDR, 0x3E, 0x80) != TWI_OK)
        return 0;
    idle_ms(20);
    return twi_write_reg(ITG3205_ADDR, 0x3E, 0x01) == TWI_OK &&
           twi_write_reg(ITG3205_ADDR, 0x16, 0x1B) == TWI_OK &&
           twi_write_reg(ITG3205_ADDR, 0x15, 9) == TWI_OK;
}

uint8_t itg3205_read(int16_t *temp, int16_t xyz[3])
{
    uint8_t b[8];
    if (twi_read_regs(ITG3205_ADDR, 0x1B, b, 8) != TWI_OK)
        return 0;
    *temp = (int16_t)(((uint16_t)b[0] << 8) | b[1]);
    for (uint8_t i = 0; i < 3; i++)
        xyz[i] = (int16_t)(((uint16_t)b[2 + 2 * i] << 8) | b[3 + 2 * i]);
    return 1;
}
