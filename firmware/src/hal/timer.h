/* Time base.
 * - Timer1, CTC, clk/64: the tick interrupt at TICK_HZ (OCR1A = F_CPU / 64 /
 *   TICK_HZ - 1; exact for 10 Hz and 100 Hz at 16 MHz).
 * - Timer3, normal mode, clk/1, overflow interrupt extends it to a 32-bit
 *   cycle counter, so step costs are measured in exact CPU cycles. */
#ifndef HAL_TIMER_H
#define HAL_TIMER_H
#include <stdint.h>

/* Starts the cycle counter (Timer3). */
void timer_init(void);
/* Starts the tick (Timer1); the first tick comes one period later. */
void tick_start(void);
/* CPU cycles since timer_init (wraps after 268 s). */
uint32_t cycles_now(void);
/* The low 16 bits of cycles_now (TCNT3 itself, read with interrupts
 * masked: an interrupt that reads a Timer3 register between the two byte
 * reads would change the latched high byte): differences of up to 65 535
 * cycles, the estimator's stage clock (about 40 cycles a call less than
 * cycles_now: 287 a step over its seven calls). */
uint16_t cycles_now16(void);
/* Timer ticks since timer_init, and the cycle count at the latest tick. */
void tick_take(uint32_t *ticks, uint32_t *stamp);
/* Number of tick interrupts not yet taken. */
uint8_t tick_pending(void);
/* SLEEP (idle) until an interrupt has run. */
void idle_until_interrupt(void);
/* SLEEP (idle) until no earlier than ms milliseconds from now. */
void idle_ms(uint16_t ms);
/* Below 100 Hz, a point PRE_TICK_MS before each tick (Timer1 OCR1B): the
 * LiDAR's measurement is started there, so that the tick reads a distance
 * measured just before it instead of one started at the tick before
 * (lidar_lite_v3.c). 12 ms: the bias-corrected measurement (~4.5 ms) is
 * over by the tick, and the read's busy bound (10 ms after the command)
 * has passed, so its first poll decides as before. */
#if TICK_HZ < 100
#define PRE_TICK_MS 12u
/* SLEEP (idle) until the pre-tick point or a pending tick; 1 if the
 * pre-tick point came (and no tick is pending yet). */
uint8_t wait_pre_tick(void);
#endif
#endif
#ifndef HAL_TIMER_WAIT_TICK
#define HAL_TIMER_WAIT_TICK
/* SLEEP (idle) until a tick interrupt is pending. */
void wait_tick(void);
#endif
