/* HMC5883L magnetometer at 0x1E (SENSORS.md §5.1). */
#ifndef DRV_HMC5883L_H
#define DRV_HMC5883L_H
#include <stdint.h>
#define HMC5883L_ADDR 0x1E
/* Checks identification 'H' '4' '3'; CRA = 0x18 (1 sample, 75 Hz), CRB =
 * 0x20 (±1.3 Ga, 1090 LSB/Ga), MR = 0x00 (continuous). Returns PODA_FAULT_* bits: 0 if present and
 * configured, INVALID for another identification. */
uint8_t hmc5883l_init(uint8_t id[3]);
/* Its sample rate in that configuration. */
#define HMC5883L_ODR_HZ 75
/* What an axis reads when its ADC over- or underflowed. */
#define HMC5883L_OVERFLOW (-4096)
/* Reads SR, then all six data bytes (X, Z, Y on the device) into x, y, z.
 * *fresh is SR's RDY before the data read: a measurement was placed in the
 * output since the last full read, which clears it (SENSORS.md §5.1.5; the
 * pointer goes from 0x08 back to 0x03, so SR is a transaction of its own).
 * Returns PODA_FAULT_* bits: a TWI failure, or RANGE for an axis at -4096. */
uint8_t hmc5883l_read(int16_t xyz[3], uint8_t *fresh);
/* Reads SR alone; *set is its RDY. Right after hmc5883l_read a working part
 * shows it clear, unless a measurement came in the ~100 us since; a part
 * frozen with it set shows it set still. Returns PODA_FAULT_* bits: a TWI
 * failure. */
uint8_t hmc5883l_ready(uint8_t *set);
#endif
