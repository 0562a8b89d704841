/* The estimator configuration on the wire and in EEPROM. */
#ifndef CONFIG_STORE_H
#define CONFIG_STORE_H
#include "estimator/estimator.h"
#include "poda_proto.h"

void config_to_wire(const est_config_t *c, uint32_t effective_seq, uint8_t source, poda_config_t *w);
void config_from_wire(const poda_config_t *w, est_config_t *c);
/* 1 if a configuration from the host is usable: every variance, dt and g
 * positive and finite, thresholds finite, gyro_bias_n > 0, X finite, a
 * known profile, a LIDAR bias table of at most 16 finite points with
 * strictly increasing readings, the flight parameters in range. A bad one
 * is rejected (it could make the filters divide by zero or go NaN). */
uint8_t config_valid(const poda_config_t *w);
/* Loads X from EEPROM if a valid record is there; returns 1 if it was. */
uint8_t config_load_x(float x[12]);
/* Stores X in EEPROM (magic, the 12 floats, CRC-16). */
void config_store_x(const float x[12]);
#endif
