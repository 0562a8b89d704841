/* ADXL345 accelerometer at 0x53 (SENSORS.md §3). */
#ifndef DRV_ADXL345_H
#define DRV_ADXL345_H
#include <stdint.h>
#define ADXL345_ADDR 0x53
#define ADXL345_DEVID 0xE5
/* An axis at +-4095 (the end of the 13-bit full-resolution range, +-16 g)
 * or beyond is out of range. */
#define ADXL345_FULL_SCALE 4095
/* The output data rate adxl345_init sets (BW_RATE 0x0A). */
#define ADXL345_ODR_HZ 100
/* Probes DEVID; if it matches, sets full resolution ±16 g, 100 Hz, measure.
 * *devid gets what was read (0 if the device did not answer). Returns
 * PODA_FAULT_* bits: 0 if present and configured, INVALID for another DEVID. */
uint8_t adxl345_init(uint8_t *devid);
/* Reads INT_SOURCE through DATAZ1 in one burst (8 bytes from 0x30, the
 * data little-endian). *fresh is INT_SOURCE's DATA_READY: a sample came
 * since the last data read (which clears it, SENSORS.md §3.6). Returns
 * PODA_FAULT_* bits: a TWI failure, or RANGE for an axis at the end of the
 * range. */
uint8_t adxl345_read(int16_t xyz[3], uint8_t *fresh);
/* Reads INT_SOURCE alone; *set is its DATA_READY. Right after a data read
 * (which clears it) a working part shows it clear, unless a sample came in
 * the ~100 us since; a part frozen with it set shows it set still. Returns
 * PODA_FAULT_* bits: a TWI failure. */
uint8_t adxl345_ready(uint8_t *set);
/* Reads DATAZ1 (0x37) alone: a data read clears DATA_READY, and the data
 * registers keep their sample. Returns PODA_FAULT_* bits: a TWI failure. */
uint8_t adxl345_clear_ready(void);
#endif
