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

/* ctrl_meas: osrs_t x2, osrs_p x16, forced mode (one conversion, 37.5 ms
 * typical, 43.2 ms at most, then back to sleep: BMP-DS §3.8.1). */
#define BMP280_CTRL_MEAS 0x55
/* status: a conversion is running. */
#define BMP280_STATUS_MEASURING 0x08
/* Checks chip id 0x58, soft reset, reads the 24 trimming bytes (raw copy in
 * calib_raw), then config 0xF5 = 0x00 (filter off) and ctrl_meas 0xF4 =
 * BMP280_CTRL_MEAS (the first conversion) as one (register, value) pair
 * transaction. Returns PODA_FAULT_* bits: 0 if present and configured,
 * INVALID for another chip id. */
uint8_t bmp280_init(uint8_t *id, uint8_t calib_raw[24]);
/* Reads a second at most: each read starts a conversion the next must find
 * done (43.2 ms at most: 23 Hz; every tick at 10 Hz, every 5th at 100 Hz,
 * every 12th at 250 Hz). */
#define BMP280_RATE_HZ 20
/* What a channel reads when it was skipped (or before the first conversion). */
#define BMP280_SKIPPED 0x80000UL
/* Reads status, ctrl_meas and the six data bytes (0xF3..0xFC) in one burst
 * (the data shadowed), then starts the next conversion and reads status
 * again. Returns PODA_FAULT_* bits: a TWI failure, INVALID for a skipped
 * channel, STALE when the conversion the last read started is not done
 * (the data are the one before) or the new one does not show measuring (a
 * part that stopped converting). */
uint8_t bmp280_read(uint32_t *adc_t, uint32_t *adc_p);
/* Datasheet 32-bit integer compensation (the shift form, SENSORS.md §6.7). */
int32_t bmp280_compensate_t(const bmp280_calib_t *c, int32_t adc_t, int32_t *t_fine);
uint32_t bmp280_compensate_p(const bmp280_calib_t *c, int32_t adc_p, int32_t t_fine);
/* Decodes the 24 trimming bytes into bmp280_calib (done by bmp280_init). */
void bmp280_set_calibration(const uint8_t calib_raw[24]);
/* The trimming words decoded at init. */
extern bmp280_calib_t bmp280_calib;
#endif
