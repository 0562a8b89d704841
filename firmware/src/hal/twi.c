/* TWI master, interrupt-driven, 400 kHz: TWBR = (F_CPU / 400 kHz - 16) / 2
 * = 12 with prescaler 1.
 *
 * The calls keep their blocking shape (one transaction each), but the CPU
 * does not spin on TWINT while the bus moves a byte (9 SCL periods, 360 CPU
 * cycles at 400 kHz): the caller starts the transaction (START, with TWIE
 * set) and SLEEPs (idle mode, in which the TWI runs); the TWI interrupt
 * takes each status and writes the next step itself (address, data byte,
 * ACK or NACK for the next byte read, STOP), so the bus waits only for the
 * handler, not for the main code to wake. The outcome is the same as
 * polling each status in turn: the same steps, the same checks and the
 * same twi_result_t for each status. Every interrupt either clears TWINT
 * (the next step) or sends STOP, so the level-triggered TWI interrupt does
 * not re-enter.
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
/* The transaction is still under way (not a twi_result_t). */
#define TWI_BUSY 0xFFu

#define TWCR_GO (_BV(TWINT) | _BV(TWEN) | _BV(TWIE))

volatile uint16_t twi_timeouts;
/* The transaction the interrupt runs: SLA+R/W, the next byte to write or
 * read into, how many are left; its result (TWI_BUSY until the interrupt
 * has sent STOP). */
static uint8_t t_sla;
static uint8_t *t_buf;
static uint8_t t_left;
static volatile uint8_t t_result;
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

/* The TWI interrupt, one per status: the next step of the transaction, or
 * done(result): STOP (TWCR = TWINT | TWEN | TWSTO) and t_result = result
 * for the caller. Written out in assembly, as the UART's:
 * it saves the four registers it uses and SREG, and tests the statuses in
 * the order they come most often (a data byte read, a byte written), about
 * 65 cycles with the vector where the compiler's version (ten registers
 * saved, a compare tree) took about 105. Per status:
 *   START, REP_START: TWDR = t_sla, TWCR = GO (TWSTA cleared);
 *   MT_SLA_ACK, MT_DATA_ACK: the next byte (t_left--, TWDR = *t_buf++, GO),
 *     or done(TWI_OK) when none is left;
 *   MT_SLA_NACK, MR_SLA_NACK: done(TWI_NACK_ADDR);
 *   MT_DATA_NACK: done(TWI_NACK_DATA);
 *   MR_SLA_ACK: done(TWI_OK) for no byte, else GO with TWEA (ACK) when
 *     more than one byte is to come;
 *   MR_DATA_ACK: an ACK was expected (t_left > 1): store TWDR, t_left--,
 *     GO (TWEA while t_left > 1); else done(TWI_BUS_ERROR);
 *   MR_DATA_NACK: the last byte (t_left == 1): store it, t_left = 0,
 *     done(TWI_OK); else done(TWI_BUS_ERROR);
 *   any other (a START that did not happen, arbitration lost, a bus
 *     error): done(TWI_BUS_ERROR). */
ISR(TWI_vect, ISR_NAKED)
{
    __asm volatile("push r24\n\t"
                   "in r24, __SREG__\n\t"
                   "push r24\n\t"
                   "push r25\n\t"
                   "push r30\n\t"
                   "push r31\n\t"
                   "lds r24, %[twsr]\n\t"
                   "andi r24, 0xF8\n\t"
                   "cpi r24, %[mr_data_ack]\n\t"
                   "brne 1f\n\t"
                   "rjmp 20f\n"
                   "1:\n\t"
                   "cpi r24, %[mt_data_ack]\n\t"
                   "brne 1f\n\t"
                   "rjmp 12f\n"
                   "1:\n\t"
                   "cpi r24, %[mt_sla_ack]\n\t"
                   "brne 1f\n\t"
                   "rjmp 12f\n"
                   "1:\n\t"
                   "cpi r24, %[start]\n\t"
                   "brne 1f\n\t"
                   "rjmp 11f\n"
                   "1:\n\t"
                   "cpi r24, %[rep_start]\n\t"
                   "brne 1f\n\t"
                   "rjmp 11f\n"
                   "1:\n\t"
                   "cpi r24, %[mr_sla_ack]\n\t"
                   "brne 1f\n\t"
                   "rjmp 15f\n"
                   "1:\n\t"
                   "cpi r24, %[mr_data_nack]\n\t"
                   "brne 1f\n\t"
                   "rjmp 22f\n"
                   "1:\n\t"
                   "cpi r24, %[mt_sla_nack]\n\t"
                   "brne 1f\n\t"
                   "rjmp 30f\n"
                   "1:\n\t"
                   "cpi r24, %[mr_sla_nack]\n\t"
                   "brne 1f\n\t"
                   "rjmp 30f\n"
                   "1:\n\t"
                   "cpi r24, %[mt_data_nack]\n\t"
                   "brne 1f\n\t"
                   "rjmp 31f\n"
                   "1:\n\t"
                   "rjmp 32f\n"
                   /* START, REP_START */
                   "11:\n\t"
                   "lds r24, %[sla]\n\t"
                   "sts %[twdr], r24\n\t"
                   "ldi r24, %[go]\n\t"
                   "sts %[twcr], r24\n\t"
                   "rjmp 90f\n"
                   /* MT_SLA_ACK, MT_DATA_ACK */
                   "12:\n\t"
                   "lds r25, %[left]\n\t"
                   "tst r25\n\t"
                   "brne 1f\n\t"
                   "rjmp 33f\n"
                   "1:\n\t"
                   "dec r25\n\t"
                   "sts %[left], r25\n\t"
                   "lds r30, %[buf]\n\t"
                   "lds r31, %[buf]+1\n\t"
                   "ld r24, Z+\n\t"
                   "sts %[buf], r30\n\t"
                   "sts %[buf]+1, r31\n\t"
                   "sts %[twdr], r24\n\t"
                   "ldi r24, %[go]\n\t"
                   "sts %[twcr], r24\n\t"
                   "rjmp 90f\n"
                   /* MR_SLA_ACK */
                   "15:\n\t"
                   "lds r25, %[left]\n\t"
                   "tst r25\n\t"
                   "brne 1f\n\t"
                   "rjmp 33f\n"
                   "1:\n\t"
                   "ldi r24, %[go]\n\t"
                   "cpi r25, 2\n\t"
                   "brlo 16f\n\t"
                   "ori r24, %[twea]\n"
                   "16:\n\t"
                   "sts %[twcr], r24\n\t"
                   "rjmp 90f\n"
                   /* MR_DATA_ACK */
                   "20:\n\t"
                   "lds r25, %[left]\n\t"
                   "cpi r25, 2\n\t"
                   "brsh 1f\n\t"
                   "rjmp 32f\n"
                   "1:\n\t"
                   "lds r30, %[buf]\n\t"
                   "lds r31, %[buf]+1\n\t"
                   "lds r24, %[twdr]\n\t"
                   "st Z+, r24\n\t"
                   "sts %[buf], r30\n\t"
                   "sts %[buf]+1, r31\n\t"
                   "dec r25\n\t"
                   "sts %[left], r25\n\t"
                   "ldi r24, %[go]\n\t"
                   "cpi r25, 2\n\t"
                   "brlo 21f\n\t"
                   "ori r24, %[twea]\n"
                   "21:\n\t"
                   "sts %[twcr], r24\n\t"
                   "rjmp 90f\n"
                   /* MR_DATA_NACK */
                   "22:\n\t"
                   "lds r25, %[left]\n\t"
                   "cpi r25, 1\n\t"
                   "breq 1f\n\t"
                   "rjmp 32f\n"
                   "1:\n\t"
                   "lds r30, %[buf]\n\t"
                   "lds r31, %[buf]+1\n\t"
                   "lds r24, %[twdr]\n\t"
                   "st Z, r24\n\t"
                   "ldi r25, 0\n\t"
                   "sts %[left], r25\n\t"
                   "rjmp 40f\n"
                   /* the results: r25, then done */
                   "30:\n\t"
                   "ldi r25, %[nack_addr]\n\t"
                   "rjmp 40f\n"
                   "31:\n\t"
                   "ldi r25, %[nack_data]\n\t"
                   "rjmp 40f\n"
                   "32:\n\t"
                   "ldi r25, %[bus_error]\n\t"
                   "rjmp 40f\n"
                   "33:\n\t"
                   "ldi r25, %[ok]\n"
                   "40:\n\t"
                   "ldi r24, %[stop]\n\t"
                   "sts %[twcr], r24\n\t"
                   "sts %[result], r25\n"
                   "90:\n\t"
                   "pop r31\n\t"
                   "pop r30\n\t"
                   "pop r25\n\t"
                   "pop r24\n\t"
                   "out __SREG__, r24\n\t"
                   "pop r24\n\t"
                   "reti\n\t"
                   :
                   : [twsr] "i"(_SFR_MEM_ADDR(TWSR)), [twdr] "i"(_SFR_MEM_ADDR(TWDR)), [twcr] "i"(_SFR_MEM_ADDR(TWCR)),
                     [sla] "i"(&t_sla), [buf] "i"(&t_buf), [left] "i"(&t_left), [result] "i"(&t_result),
                     [go] "M"(TWCR_GO), [twea] "M"(_BV(TWEA)), [stop] "M"(_BV(TWINT) | _BV(TWEN) | _BV(TWSTO)),
                     [start] "M"(TW_START), [rep_start] "M"(TW_REP_START), [mt_sla_ack] "M"(TW_MT_SLA_ACK),
                     [mt_data_ack] "M"(TW_MT_DATA_ACK), [mt_sla_nack] "M"(TW_MT_SLA_NACK),
                     [mr_sla_nack] "M"(TW_MR_SLA_NACK), [mt_data_nack] "M"(TW_MT_DATA_NACK),
                     [mr_sla_ack] "M"(TW_MR_SLA_ACK), [mr_data_ack] "M"(TW_MR_DATA_ACK),
                     [mr_data_nack] "M"(TW_MR_DATA_NACK), [ok] "M"(TWI_OK), [nack_addr] "M"(TWI_NACK_ADDR),
                     [nack_data] "M"(TWI_NACK_DATA), [bus_error] "M"(TWI_BUS_ERROR));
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
    TWCR = 0;
    TWCR = _BV(TWEN);
    twi_timeouts++;
}

/* Runs one transaction to its STOP, sleeping while the interrupt moves it. */
static twi_result_t twi_run(uint8_t sla, uint8_t *buf, uint8_t n)
{
    t_sla = sla;
    t_buf = buf;
    t_left = n;
    t_result = TWI_BUSY;
    twi_deadline(n);
    __asm volatile("" ::: "memory"); /* the transaction is in memory before the interrupt can run */
    TWCR = TWCR_GO | _BV(TWSTA);
    sleep_enable();
    cli();
    while (t_result == TWI_BUSY) {
        if (twi_expired) {
            sei();
            sleep_disable();
            TCCR5B = 0;
            twi_reset();
            return TWI_TIMEOUT;
        }
        sei(); /* the instruction after SEI runs before any interrupt */
        sleep_cpu();
        cli();
    }
    sei();
    sleep_disable();
    TCCR5B = 0;
    uint16_t k = TWI_STOP_BOUND;
    while (TWCR & _BV(TWSTO)) {
        if (--k == 0) {
            twi_reset();
            break;
        }
    }
    return (twi_result_t)t_result;
}

twi_result_t twi_write(uint8_t addr7, const uint8_t *data, uint8_t n)
{
    /* The interrupt only reads through t_buf in a write. */
    return twi_run((uint8_t)(addr7 << 1), (uint8_t *)data, n);
}

twi_result_t twi_read(uint8_t addr7, uint8_t *data, uint8_t n)
{
    return twi_run((uint8_t)((addr7 << 1) | 1), data, n);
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
