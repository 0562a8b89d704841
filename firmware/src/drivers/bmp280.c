/* BMP280 driver. Writes are (register, value) pairs: the BMP280 does not
 * auto-increment on writes (SENSORS.md §6.5). Forced mode: each read takes
 * the conversion the last one started and starts the next, so a part that
 * stopped converting (no data-ready flag tells it in normal mode) is seen
 * at the read: the last conversion not done, or the new one not started. */
#include "drivers/bmp280.h"
#include "drivers/fault.h"
#include "hal/timer.h"
#include "hal/twi.h"

bmp280_calib_t bmp280_calib;

static uint16_t le16(const uint8_t *b)
{
    return (uint16_t)b[0] | ((uint16_t)b[1] << 8);
}

uint8_t bmp280_init(uint8_t *id, uint8_t calib_raw[24])
{
    *id = 0;
    for (uint8_t i = 0; i < 24; i++)
        calib_raw[i] = 0;
    twi_result_t r = twi_read_regs(BMP280_ADDR, 0xD0, id, 1);
    if (r != TWI_OK) {
        *id = 0;
        return twi_fault(r);
    }
    if (*id != BMP280_CHIP_ID)
        return PODA_FAULT_INVALID;
    if ((r = twi_write_reg(BMP280_ADDR, 0xE0, 0xB6)) != TWI_OK)
        return twi_fault(r);
    idle_ms(12); /* Bosch: 2 ms start-up, then 10 ms */
    if ((r = twi_read_regs(BMP280_ADDR, 0x88, calib_raw, 24)) != TWI_OK)
        return twi_fault(r);
    bmp280_set_calibration(calib_raw);
    const uint8_t cfg[4] = {0xF5, 0x00, 0xF4, BMP280_CTRL_MEAS};
    return twi_fault(twi_write(BMP280_ADDR, cfg, 4));
}

void bmp280_set_calibration(const uint8_t calib_raw[24])
{
    bmp280_calib_t *c = &bmp280_calib;
    c->t1 = le16(calib_raw + 0);
    c->t2 = (int16_t)le16(calib_raw + 2);
    c->t3 = (int16_t)le16(calib_raw + 4);
    c->p1 = le16(calib_raw + 6);
    c->p2 = (int16_t)le16(calib_raw + 8);
    c->p3 = (int16_t)le16(calib_raw + 10);
    c->p4 = (int16_t)le16(calib_raw + 12);
    c->p5 = (int16_t)le16(calib_raw + 14);
    c->p6 = (int16_t)le16(calib_raw + 16);
    c->p7 = (int16_t)le16(calib_raw + 18);
    c->p8 = (int16_t)le16(calib_raw + 20);
    c->p9 = (int16_t)le16(calib_raw + 22);
}

uint8_t bmp280_read(uint32_t *adc_t, uint32_t *adc_p)
{
    /* status, ctrl_meas, config, 0xF6 (reserved, reads 0), then the data */
    uint8_t b[10];
    twi_result_t r = twi_read_regs(BMP280_ADDR, 0xF3, b, 10);
    if (r != TWI_OK)
        return twi_fault(r);
    const uint8_t *d = b + 4;
    *adc_p = ((uint32_t)d[0] << 12) | ((uint32_t)d[1] << 4) | (d[2] >> 4);
    *adc_t = ((uint32_t)d[3] << 12) | ((uint32_t)d[4] << 4) | (d[5] >> 4);
    uint8_t f = (*adc_p == BMP280_SKIPPED || *adc_t == BMP280_SKIPPED) ? PODA_FAULT_INVALID : 0;
    /* The conversion the last read started is not done: measuring, or the
     * mode bits not back to sleep. */
    if ((b[0] & BMP280_STATUS_MEASURING) || (b[1] & 0x03))
        f |= PODA_FAULT_STALE;
    if ((r = twi_write_reg(BMP280_ADDR, 0xF4, BMP280_CTRL_MEAS)) != TWI_OK)
        return twi_fault(r);
    /* The next one must show measuring at once. */
    uint8_t status = 0;
    if ((r = twi_read_regs(BMP280_ADDR, 0xF3, &status, 1)) != TWI_OK)
        return twi_fault(r);
    if (!(status & BMP280_STATUS_MEASURING))
        f |= PODA_FAULT_STALE;
    return f;
}

int32_t bmp280_compensate_t(const bmp280_calib_t *c, int32_t adc_t, int32_t *t_fine)
{
    int32_t var1 = (((adc_t >> 3) - ((int32_t)c->t1 << 1)) * (int32_t)c->t2) >> 11;
    int32_t d = (adc_t >> 4) - (int32_t)c->t1;
    int32_t var2 = (((d * d) >> 12) * (int32_t)c->t3) >> 14;
    *t_fine = var1 + var2;
    return (*t_fine * 5 + 128) >> 8;
}

uint32_t bmp280_compensate_p(const bmp280_calib_t *c, int32_t adc_p, int32_t t_fine)
{
    int32_t var1 = (t_fine >> 1) - (int32_t)64000;
    int32_t s = var1 >> 2;
    int32_t var2 = ((s * s) >> 11) * (int32_t)c->p6;
    var2 = var2 + var1 * (int32_t)c->p5 * 2;
    var2 = (var2 >> 2) + ((int32_t)c->p4 << 16);
    var1 = ((((int32_t)c->p3 * ((s * s) >> 13)) >> 3) + (((int32_t)c->p2 * var1) >> 1)) >> 18;
    var1 = ((32768L + var1) * (int32_t)c->p1) >> 15;
    if (var1 == 0)
        return 0; /* guards the division */
    uint32_t p = ((uint32_t)(1048576L - adc_p) - (uint32_t)(var2 >> 12)) * 3125u;
    if (p < 0x80000000UL)
        p = (p << 1) / (uint32_t)var1;
    else
        p = (p / (uint32_t)var1) * 2;
    int32_t c9 = ((int32_t)c->p9 * (int32_t)(((p >> 3) * (p >> 3)) >> 13)) >> 12;
    int32_t c8 = ((int32_t)(p >> 2) * (int32_t)c->p8) >> 13;
    return (uint32_t)((int32_t)p + ((c9 + c8 + c->p7) >> 4));
}
