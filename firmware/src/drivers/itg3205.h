/* ITG-3205 gyro at 0x68 (SENSORS.md §4). */
#ifndef DRV_ITG3205_H
#define DRV_ITG3205_H
#include <stdint.h>
#define ITG3205_ADDR 0x68
/* Checks WHO_AM_I & 0x7E == 0x68, resets, PLL on X gyro, 100 Hz, FS_SEL = 3,
 * 42 Hz low-pass. Returns PODA_FAULT_* bits: 0 if present and configured,
 * INVALID for another WHO_AM_I. */
uint8_t itg3205_init(uint8_t *whoami);
/* The sample rate itg3205_init sets (1 kHz internal / (SMPLRT_DIV 9 + 1)). */
#define ITG3205_ODR_HZ 100
/* Reads INT_STATUS, TEMP, X, Y, Z (9 bytes from 0x1A, big-endian). *fresh
 * is INT_STATUS's RAW_DATA_RDY: a sample came since the last read of
 * INT_STATUS, which clears it (SENSORS.md §4). Returns PODA_FAULT_* bits: a
 * TWI failure, or RANGE for a rate at -32768 or 32767. */
uint8_t itg3205_read(int16_t *temp, int16_t xyz[3], uint8_t *fresh);
/* Reads INT_STATUS alone; *set is its RAW_DATA_RDY (the read clears it).
 * Right after itg3205_read a working part shows it clear, unless a sample
 * came in the ~100 us since; a part frozen with it set shows it set still.
 * Returns PODA_FAULT_* bits: a TWI failure. */
uint8_t itg3205_ready(uint8_t *set);
#endif
