/* TWI master, interrupt-driven, 400 kHz: TWBR = (F_CPU / 400 kHz - 16) / 2
 * = 12 with prescaler 1.
 *
 * The calls keep their blocking shape (one transaction each), but the CPU
 * does not spin on TWINT while the bus moves a byte (9 SCL periods, 360
 * CPU cycles at 400 kHz): each step is started with TWIE set and the CPU
 * SLEEPs (idle mode, in which the TWI runs) until the TWI interrupt. The
 * interrupt records the status and clears TWIE (writing TWINT as 0, which
 * leaves the flag set, so the bus stays held until the next step is
 * written); it does not re-enter, as a level-triggered TWI interrupt would
 * while TWINT is set.
 *
 * Bound: every transaction (START to STOP) has a deadline on Timer5 (CTC,
 * clk/8: one count = 8 CPU cycles = 0.5 us), TWI_POLL_BOUND counts per byte
 * on the bus (address and data bytes, one more for the START): the
 * compare interrupt wakes the CPU at the deadline even when the TWI never
 * interrupts (a bus held low, a slave stretching SCL for ever). Then the
 * peripheral is disabled and re-enabled, which releases the bus lines, and
 * the caller gets TWI_TIMEOUT. With the default bound (2000 counts, 1 ms a
 * byte) a 26-byte read may take 27 ms; it takes 0.6 ms at 400 kHz. */
#include "hal/twi.h"
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <util/twi.h>

#define TWI_FREQ 400000UL
#ifndef TWI_POLL_BOUND
#define TWI_POLL_BOUND 2000u
#endif
#if TWI_POLL_BOUND < 1 || TWI_POLL_BOUND > 32767
#error "TWI_POLL_BOUND is counts of Timer5 at clk/8 per byte, 1..32767"
#endif
/* Bytes beyond which the deadline is clamped to the 16-bit timer's range. */
#define TWI_BOUND_BYTES (0xFFFFu / TWI_POLL_BOUND)
/* The STOP condition takes a few SCL periods and raises no interrupt: a
 * short bounded poll (iterations). */
#define TWI_STOP_BOUND 2000u

volatile uint16_t twi_timeouts;
static volatile uint8_t twi_status; /* TW_STATUS at the latest interrupt */
static volatile uint8_t twi_event;  /* an interrupt came since the step was started */
static volatile uint8_t twi_expired; /* the transaction's deadline passed */

void twi_init(void)
{
    TWSR = 0; /* prescaler 1 */
    TWBR = (uint8_t)((F_CPU / TWI_FREQ - 16) / 2);
    TWCR = _BV(TWEN);
    /* Timer5: the transactions' deadline, stopped until one begins. */
    TCCR5B = 0;
    TCCR5A = 0;
    TIMSK5 = _BV(OCIE5A);
}

ISR(TWI_vect)
{
    twi_status = TW_STATUS;
    twi_event = 1;
    TWCR = _BV(TWEN);
}

ISR(TIMER5_COMPA_vect)
{
    TCCR5B = 0;
    twi_expired = 1;
}

/* Arms the deadline for a transaction moving `bytes` bytes after START. */
static void twi_deadline(uint8_t bytes)
{
    uint16_t b = (uint16_t)bytes + 2u;
    OCR5A = b >= TWI_BOUND_BYTES ? 0xFFFFu : (uint16_t)(b * TWI_POLL_BOUND);
    TCNT5 = 0;
    TIFR5 = _BV(OCF5A);
    twi_expired = 0;
    TCCR5B = _BV(WGM52) | _BV(CS51); /* CTC on OCR5A, clk/8 */
}

static void twi_reset(void)
{
    TCCR5B = 0;
    TWCR = 0;
    TWCR = _BV(TWEN);
    twi_event = 0;
    twi_timeouts++;
}

/* Starts a step (TWCR with TWINT, TWEN and TWIE) and sleeps until its
 * interrupt; returns the status code, or 0xFF when the deadline passed. */
static uint8_t twi_step(uint8_t twcr)
{
    twi_event = 0;
    TWCR = (uint8_t)(twcr | _BV(TWINT) | _BV(TWEN) | _BV(TWIE));
    cli();
    while (!twi_event) {
        if (twi_expired) {
            sei();
            twi_reset();
            return 0xFF;
        }
        sleep_enable();
        sei(); /* the instruction after SEI runs before any interrupt */
        sleep_cpu();
        sleep_disable();
        cli();
    }
    sei();
    return twi_status;
}

static void twi_stop(void)
{
    TCCR5B = 0;
    TWCR = _BV(TWINT) | _BV(TWEN) | _BV(TWSTO);
    uint16_t n = TWI_STOP_BOUND;
    while (TWCR & _BV(TWSTO)) {
        if (--n == 0) {
            twi_reset();
            return;
        }
    }
}

/* START and SLA+R/W, with the deadline for `bytes` more bytes. */
static twi_result_t twi_begin(uint8_t addr7, uint8_t read, uint8_t bytes)
{
    twi_deadline(bytes);
    uint8_t s = twi_step(_BV(TWSTA));
    if (s == 0xFF)
        return TWI_TIMEOUT;
    if (s != TW_START && s != TW_REP_START) {
        twi_stop();
        return TWI_BUS_ERROR;
    }
    TWDR = (uint8_t)(addr7 << 1) | (read ? 1 : 0);
    s = twi_step(0);
    if (s == 0xFF)
        return TWI_TIMEOUT;
    if (s == (read ? TW_MR_SLA_ACK : TW_MT_SLA_ACK))
        return TWI_OK;
    twi_stop();
    return (s == TW_MT_SLA_NACK || s == TW_MR_SLA_NACK) ? TWI_NACK_ADDR : TWI_BUS_ERROR;
}

twi_result_t twi_write(uint8_t addr7, const uint8_t *data, uint8_t n)
{
    twi_result_t r = twi_begin(addr7, 0, n);
    if (r != TWI_OK)
        return r;
    for (uint8_t i = 0; i < n; i++) {
        TWDR = data[i];
        uint8_t s = twi_step(0);
        if (s == 0xFF)
            return TWI_TIMEOUT;
        if (s != TW_MT_DATA_ACK) {
            twi_stop();
            return s == TW_MT_DATA_NACK ? TWI_NACK_DATA : TWI_BUS_ERROR;
        }
    }
    twi_stop();
    return TWI_OK;
}

twi_result_t twi_read(uint8_t addr7, uint8_t *data, uint8_t n)
{
    twi_result_t r = twi_begin(addr7, 1, n);
    if (r != TWI_OK)
        return r;
    for (uint8_t i = 0; i < n; i++) {
        uint8_t last = (uint8_t)(i + 1 == n);
        uint8_t s = twi_step(last ? 0 : _BV(TWEA));
        if (s == 0xFF)
            return TWI_TIMEOUT;
        if (s != (last ? TW_MR_DATA_NACK : TW_MR_DATA_ACK)) {
            twi_stop();
            return TWI_BUS_ERROR;
        }
        data[i] = TWDR;
    }
    twi_stop();
    return TWI_OK;
}

twi_result_t twi_write_reg(uint8_t addr7, uint8_t reg, uint8_t value)
{
    uint8_t b[2] = {reg, value};
    return twi_write(addr7, b, 2);
}

twi_result_t twi_read_regs(uint8_t addr7, uint8_t reg, uint8_t *buf, uint8_t n)
{
    twi_result_t r = twi_write(addr7, &reg, 1);
    if (r != TWI_OK)
        return r;
    return twi_read(addr7, buf, n);
}
