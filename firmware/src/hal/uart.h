/* USART0 telemetry: interrupt-driven transmit through a ring buffer.
 * 1 000 000 baud with U2X: UBRR0 = F_CPU / (8 * baud) - 1 = 1, exact at
 * 16 MHz (0 % error), and within what the Mega's USB bridge supports. */
#ifndef HAL_UART_H
#define HAL_UART_H
#include <stdint.h>

void uart_init(void);
/* Queues n bytes. Returns 1 if it had to wait for room (the buffer was full). */
uint8_t uart_write(const uint8_t *data, uint16_t n);
/* Takes one received byte; returns 0 when none is waiting. */
uint8_t uart_read(uint8_t *byte);
/* Received bytes dropped because the receive buffer was full. */
extern volatile uint16_t uart_rx_overruns;
/* Waits until every queued byte has left the shift register. */
void uart_flush(void);
#endif
