/* ADXL345 accelerometer at 0x53 (SENSORS.md §3). */
#ifndef DRV_ADXL345_H
#define DRV_ADXL345_H
#include <stdint.h>
#define ADXL345_ADDR 0x53
#define ADXL345_DEVID 0xE5
/* Probes DEVID; if it matches, sets full resolution ±16 g, 100 Hz, measure.
 * *devid gets what was read (0 if the device did not answer). Returns 1 if present. */
uint8_t adxl345_init(uint8_t *devid);
/* Reads DATAX0..DATAZ1 in one burst. Returns 1 on success. */
uint8_t adxl345_read(int16_t xyz[3]);
#endif
