/* BMP280 barometer at 0x77 (SENSORS.md §6). */
#ifndef DRV_BMP280_H
#define DRV_BMP280_H
#include <stdint.h>
#define BMP280_ADDR 0x77
#define BMP280_CHIP_ID 0x58

typedef struct {
    uint16_t t1;
    int16_t t2, t3;
    uint16_t p1;
    int16_t p2, p3, p4, p5, p6, p7, p8, p9;
} bmp280_calib_t;

/* Checks chip id 0x58, soft reset, reads the 24 trimming bytes (raw copy in
 * calib_raw), then config 0xF5 = 0x00 (t_sb 0.5 ms, filter off) and ctrl_meas
 * 0xF4 = 0x57 (osrs_t x2, osrs_p x16, normal mode: one conversion every
 * 38 ms) as one (register, value) pair transaction. Returns PODA_FAULT_*
 * bits: 0 if present and configured, INVALID for another chip id. */
uint8_t bmp280_init(uint8_t *id, uint8_t calib_raw[24]);
/* Its conversions a second in that configuration, rounded down (37.5 ms
 * typical + 0.5 ms standby: 26.3). */
#define BMP280_RATE_HZ 26
/* What a channel reads when it was skipped (or before the first conversion). */
#define BMP280_SKIPPED 0x80000UL
/* Reads the six data bytes 0xF7..0xFC in one burst (shadowed). Returns
 * PODA_FAULT_* bits: a TWI failure, or INVALID for a skipped channel. */
uint8_t bmp280_read(uint32_t *adc_t, uint32_t *adc_p);
/* Datasheet 32-bit integer compensation (the shift form, SENSORS.md §6.7). */
int32_t bmp280_compensate_t(const bmp280_calib_t *c, int32_t adc_t, int32_t *t_fine);
uint32_t bmp280_compensate_p(const bmp280_calib_t *c, int32_t adc_p, int32_t t_fine);
/* Decodes the 24 trimming bytes into bmp280_calib (done by bmp280_init). */
void bmp280_set_calibration(const uint8_t calib_raw[24]);
/* The trimming words decoded at init. */
extern bmp280_calib_t bmp280_calib;
#endif
