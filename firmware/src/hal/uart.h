/* USART0 telemetry: interrupt-driven transmit from two frame buffers (one
 * on the line, one queued or being filled), with no copy.
 * 1 000 000 baud with U2X: UBRR0 = F_CPU / (8 * baud) - 1 = 1, exact at
 * 16 MHz (0 % error), and within what the Mega's USB bridge supports. */
#ifndef HAL_UART_H
#define HAL_UART_H
#include <stdint.h>

/* A transmit buffer's size: the largest COBS-encoded frame (telemetry.c). */
#define UART_TX_BUF 326u

void uart_init(void);
/* A free transmit buffer of UART_TX_BUF bytes to encode a frame into, for
 * uart_tx_send; waits (sets *stalled) while both are on the line or queued. */
uint8_t *uart_tx_acquire(uint8_t *stalled);
/* Sends the first n bytes of a buffer from uart_tx_acquire (n <= UART_TX_BUF):
 * at once, or after the one on the line. The buffer is the UART's until sent. */
void uart_tx_send(uint8_t *buf, uint16_t n);
/* Queues a copy of n bytes. Returns 1 if it had to wait for a free buffer. */
uint8_t uart_write(const uint8_t *data, uint16_t n);
/* Takes one received byte; returns 0 when none is waiting. */
uint8_t uart_read(uint8_t *byte);
/* Received bytes dropped because the receive buffer was full. */
extern volatile uint16_t uart_rx_overruns;
/* Waits until every queued byte is in the USART (the last two leave within
 * 20 us at 1 Mbaud). */
void uart_flush(void);
#endif
