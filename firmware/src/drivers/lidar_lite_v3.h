/* Garmin LIDAR-Lite v3 at 0x62 (SENSORS.md §7). */
#ifndef DRV_LIDAR_LITE_V3_H
#define DRV_LIDAR_LITE_V3_H
#include <stdint.h>
#define LIDAR_ADDR 0x62
/* Address probe (it has no ID register), STATUS read, Garmin's configure(0)
 * (0x02 = 0x80, 0x04 = 0x08, 0x1C = 0x00), then starts the first
 * measurement. Returns PODA_FAULT_* bits: 0 if present and configured. */
uint8_t lidar_init(uint8_t *status);
/* Polls STATUS until not busy (bounded), reads the distance from 0x8F (two
 * bytes, auto-increment), then (at 100 Hz and above) starts the next
 * measurement with ACQ_COMMAND = 0x04 (receiver bias correction), and
 * reads STATUS once more: busy, the command was taken. The measurement is
 * thus pipelined there: each tick reads the one started the tick before.
 * Below 100 Hz lidar_start_before_tick starts it. */
/* Returns PODA_FAULT_* bits: a TWI failure, TIMEOUT if the busy flag did
 * not clear within the poll bound (the distance is the previous one), INVALID
 * for a reading of LIDAR_INVALID_CM or less (no return), STALE when the
 * command before was not taken (STATUS idle right after it: the distance is
 * not a new one). */
uint8_t lidar_read(uint16_t *cm, uint8_t *status);
/* Below 100 Hz (PRE_TICK_MS, hal/timer.h) the measurement a tick reads is
 * started here, at the pre-tick point, not by the read of the tick
 * before; lidar_read then starts none, and starts and waits for one
 * itself when this was not called since its last read. */
void lidar_start_before_tick(void);
/* The fastest the firmware reads it (main.c READ_EVERY: every 2nd tick of
 * the 250 Hz build, every tick below): each read starts the next
 * bias-corrected measurement, about 4.5 ms, which a read 4 ms later had to
 * wait for; at 250 Hz reading it every tick with the plain 3.7 ms
 * acquisition kept the loop behind its tick (123 late ticks in 60 s). */
#define LIDAR_RATE_HZ 125
/* Readings at or below this are not ranges (1 cm: no return). */
#define LIDAR_INVALID_CM 1u
#endif
