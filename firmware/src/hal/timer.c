#include "hal/timer.h"
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>

#if (F_CPU / 64UL) % TICK_HZ != 0 || (F_CPU / 64UL / TICK_HZ) > 65536UL
#error "TICK_HZ must divide F_CPU / 64 and give a period that fits Timer1"
#endif

static volatile uint16_t cyc_hi;
static volatile uint32_t tick_count;
static volatile uint32_t tick_stamp;
static volatile uint8_t ticks_pending;

/* SLEEP (idle) until cond holds, with SE kept set between wakes (the CPU
 * wakes once per telemetry byte, the UDRE interrupt: a check and a SLEEP a
 * wake); cond is tested with interrupts off, and they stay off when it
 * holds. wait_tick and wait_pre_tick. */
#define SLEEP_UNTIL(cond) \
    do { \
        sleep_enable(); \
        for (;;) { \
            cli(); \
            if (cond) \
                break; \
            sei(); /* the instruction after SEI runs before any interrupt */ \
            sleep_cpu(); \
        } \
    } while (0)
#ifdef PRE_TICK_MS
#define PRE_TICK_COUNTS (PRE_TICK_MS * (F_CPU / 64UL / 1000UL))
#if PRE_TICK_COUNTS >= F_CPU / 64UL / TICK_HZ
#error "PRE_TICK_MS must be shorter than the tick period"
#endif
static volatile uint8_t pre_tick_due;
#endif

void timer_init(void)
{
    /* Timer3: free-running clk/1, overflow extends to 32 bits. */
    TCCR3A = 0;
    TCNT3 = 0;
    TIFR3 = _BV(TOV3);
    TIMSK3 = _BV(TOIE3);
    TCCR3B = _BV(CS30);
    set_sleep_mode(SLEEP_MODE_IDLE);
}

void tick_start(void)
{
    /* Timer1: CTC on OCR1A, clk/64; the first tick one period from now. */
    uint8_t s = SREG;
    cli();
    TCCR1B = 0;
    TCCR1A = 0;
    TCNT1 = 0;
    OCR1A = (uint16_t)(F_CPU / 64UL / TICK_HZ - 1);
#ifdef PRE_TICK_MS
    OCR1B = (uint16_t)(F_CPU / 64UL / TICK_HZ - 1 - PRE_TICK_COUNTS);
    TIFR1 = _BV(OCF1A) | _BV(OCF1B);
    TIMSK1 = _BV(OCIE1A) | _BV(OCIE1B);
    pre_tick_due = 0;
#else
    TIFR1 = _BV(OCF1A);
    TIMSK1 = _BV(OCIE1A);
#endif
    tick_count = 0;
    ticks_pending = 0;
    TCCR1B = _BV(WGM12) | _BV(CS11) | _BV(CS10);
    SREG = s;
}

ISR(TIMER3_OVF_vect)
{
    cyc_hi++;
}

/* With interrupts off: the 32-bit count, allowing for a pending overflow. */
static uint32_t cycles_locked(void)
{
    uint16_t lo = TCNT3;
    uint16_t hi = cyc_hi;
    if ((TIFR3 & _BV(TOV3)) && lo < 0x8000u)
        hi++;
    return ((uint32_t)hi << 16) | lo;
}

uint32_t cycles_now(void)
{
    uint8_t s = SREG;
    cli();
    uint32_t c = cycles_locked();
    SREG = s;
    return c;
}

uint16_t cycles_now16(void)
{
    uint8_t s = SREG;
    cli();
    uint16_t c = TCNT3;
    SREG = s;
    return c;
}

ISR(TIMER1_COMPA_vect)
{
    tick_stamp = cycles_locked();
    tick_count++;
    if (ticks_pending < 255)
        ticks_pending++;
}

#ifdef PRE_TICK_MS
ISR(TIMER1_COMPB_vect)
{
    pre_tick_due = 1;
}

uint8_t wait_pre_tick(void)
{
    SLEEP_UNTIL(pre_tick_due || ticks_pending);
    uint8_t came = pre_tick_due && !ticks_pending;
    pre_tick_due = 0;
    sei();
    sleep_disable();
    return came;
}
#endif

void tick_take(uint32_t *ticks, uint32_t *stamp)
{
    cli();
    *ticks = tick_count;
    *stamp = tick_stamp;
    ticks_pending = 0;
#ifdef PRE_TICK_MS
    pre_tick_due = 0; /* a point passed in a late step is not the next tick's */
#endif
    sei();
}

uint8_t tick_pending(void)
{
    return ticks_pending;
}

void idle_until_interrupt(void)
{
    cli();
    sleep_enable();
    sei(); /* the instruction after SEI runs before any interrupt */
    sleep_cpu();
    sleep_disable();
}

void idle_ms(uint16_t ms)
{
    uint32_t start = cycles_now();
    uint32_t span = (uint32_t)ms * (F_CPU / 1000UL);
    while (cycles_now() - start < span)
        idle_until_interrupt();
}

void wait_tick(void)
{
    SLEEP_UNTIL(ticks_pending);
    sei();
    sleep_disable();
}
