/* TWI (I2C) master at 400 kHz, interrupt-driven: each call runs one
 * transaction and SLEEPs (idle) while the bus moves it; every transaction
 * has a deadline (Timer5), so a device that never answers, or a bus held
 * low, cannot hang the loop. Uses the TWI and Timer5 interrupts; needs
 * interrupts enabled and the idle sleep mode (timer_init). */
#ifndef HAL_TWI_H
#define HAL_TWI_H
#include <stdint.h>

typedef enum {
    TWI_OK = 0,
    TWI_NACK_ADDR = 2, /* address not acknowledged (as Wire's endTransmission) */
    TWI_NACK_DATA = 3, /* data byte not acknowledged */
    TWI_BUS_ERROR = 4, /* unexpected status code */
    TWI_TIMEOUT = 5,   /* the transaction hit its deadline; the TWI was reset */
} twi_result_t;

void twi_init(void);
/* Writes n bytes (n = 0 is an address probe) then STOP. */
twi_result_t twi_write(uint8_t addr7, const uint8_t *data, uint8_t n);
/* Reads n >= 1 bytes then STOP. */
twi_result_t twi_read(uint8_t addr7, uint8_t *data, uint8_t n);
/* Writes one register. */
twi_result_t twi_write_reg(uint8_t addr7, uint8_t reg, uint8_t value);
/* Sets the register pointer (write [reg], STOP), then reads n bytes. */
twi_result_t twi_read_regs(uint8_t addr7, uint8_t reg, uint8_t *buf, uint8_t n);
/* Timeouts since boot (each one reset the TWI): deadlines hit, and STOPs
 * that did not complete within their poll bound. */
extern volatile uint16_t twi_timeouts;
#endif
