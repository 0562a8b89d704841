/* TWI master, polled, 400 kHz: TWBR = (F_CPU / 400 kHz - 16) / 2 = 12 with
 * prescaler 1. Every wait on TWINT is bounded (TWI_POLL_BOUND iterations,
 * a few hundred microseconds, far above the 9 SCL periods a byte takes);
 * on a timeout the peripheral is disabled and re-enabled, which releases
 * the bus lines, and the caller gets TWI_TIMEOUT. */
#include "hal/twi.h"
#include <avr/io.h>
#include <util/twi.h>

#define TWI_FREQ 400000UL
#ifndef TWI_POLL_BOUND
#define TWI_POLL_BOUND 2000u
#endif

volatile uint16_t twi_timeouts;

void twi_init(void)
{
    TWSR = 0; /* prescaler 1 */
    TWBR = (uint8_t)((F_CPU / TWI_FREQ - 16) / 2);
    TWCR = _BV(TWEN);
}

static void twi_reset(void)
{
    TWCR = 0;
    TWCR = _BV(TWEN);
    twi_timeouts++;
}

/* Waits for TWINT; returns the status code, or 0xFF on timeout. */
static uint8_t twi_wait(void)
{
    uint16_t n = TWI_POLL_BOUND;
    while (!(TWCR & _BV(TWINT))) {
        if (--n == 0) {
            twi_reset();
            return 0xFF;
        }
    }
    return TW_STATUS;
}

static void twi_stop(void)
{
    TWCR = _BV(TWINT) | _BV(TWEN) | _BV(TWSTO);
    uint16_t n = TWI_POLL_BOUND;
    while (TWCR & _BV(TWSTO)) {
        if (--n == 0) {
            twi_reset();
            return;
        }
    }
}

/* START (or repeated START) and SLA+R/W. */
static twi_result_t twi_begin(uint8_t addr7, uint8_t read)
{
    TWCR = _BV(TWINT) | _BV(TWEN) | _BV(TWSTA);
    uint8_t s = twi_wait();
    if (s == 0xFF)
        return TWI_TIMEOUT;
    if (s != TW_START && s != TW_REP_START) {
        twi_stop();
        return TWI_BUS_ERROR;
    }
    TWDR = (uint8_t)(addr7 << 1) | (read ? 1 : 0);
    TWCR = _BV(TWINT) | _BV(TWEN);
    s = twi_wait();
    if (s == 0xFF)
        return TWI_TIMEOUT;
    if (s == (read ? TW_MR_SLA_ACK : TW_MT_SLA_ACK))
        return TWI_OK;
    twi_stop();
    return (s == TW_MT_SLA_NACK || s == TW_MR_SLA_NACK) ? TWI_NACK_ADDR : TWI_BUS_ERROR;
}

twi_result_t twi_write(uint8_t addr7, const uint8_t *data, uint8_t n)
{
    twi_result_t r = twi_begin(addr7, 0);
    if (r != TWI_OK)
        return r;
    for (uint8_t i = 0; i < n; i++) {
        TWDR = data[i];
        TWCR = _BV(TWINT) | _BV(TWEN);
        uint8_t s = twi_wait();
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
    twi_result_t r = twi_begin(addr7, 1);
    if (r != TWI_OK)
        return r;
    for (uint8_t i = 0; i < n; i++) {
        uint8_t last = (uint8_t)(i + 1 == n);
        TWCR = _BV(TWINT) | _BV(TWEN) | (last ? 0 : _BV(TWEA));
        uint8_t s = twi_wait();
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
