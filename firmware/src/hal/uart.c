#include "hal/uart.h"
#include "hal/timer.h"
#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>

#if (F_CPU % (8UL * BAUD)) != 0
#error "BAUD is not exact at this F_CPU with U2X; pick one that divides F_CPU / 8"
#endif

#define TX_SIZE 256u /* a power of two; indices are uint8_t */
static uint8_t tx_buf[TX_SIZE];
static volatile uint8_t tx_head, tx_tail;

#define RX_SIZE 512u /* a power of two; one whole host command (SetConfig) fits */
static uint8_t rx_buf[RX_SIZE];
/* 16-bit indices: the main loop reads rx_head and writes rx_tail with
 * interrupts off, so the RX interrupt never sees half of one. */
static volatile uint16_t rx_head, rx_tail;
volatile uint16_t uart_rx_overruns;

void uart_init(void)
{
    /* U2X before UBRR: simavr derives its byte time from UBRR writes and
     * reads U2X at that moment (real hardware does not care). */
    UCSR0A = _BV(U2X0);
    UBRR0 = (uint16_t)(F_CPU / (8UL * BAUD) - 1);
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00); /* 8N1 */
    UCSR0B = _BV(TXEN0) | _BV(RXEN0) | _BV(RXCIE0);
}

ISR(USART0_RX_vect)
{
    uint8_t b = UDR0;
    uint16_t next = (uint16_t)((rx_head + 1u) & (RX_SIZE - 1u));
    if (next == rx_tail) {
        uart_rx_overruns++;
        return;
    }
    rx_buf[rx_head] = b;
    rx_head = next;
}

uint8_t uart_read(uint8_t *byte)
{
    uint16_t head;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        head = rx_head;
    }
    uint16_t tail = rx_tail; /* only this function writes it */
    if (head == tail)
        return 0;
    *byte = rx_buf[tail];
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        rx_tail = (uint16_t)((tail + 1u) & (RX_SIZE - 1u));
    }
    return 1;
}

ISR(USART0_UDRE_vect)
{
    if (tx_head == tx_tail) {
        UCSR0B &= (uint8_t)~_BV(UDRIE0);
        return;
    }
    UDR0 = tx_buf[tx_tail];
    tx_tail = (uint8_t)(tx_tail + 1);
}

uint8_t uart_write(const uint8_t *data, uint16_t n)
{
    uint8_t stalled = 0;
    for (uint16_t i = 0; i < n; i++) {
        uint8_t next = (uint8_t)(tx_head + 1);
        while (next == tx_tail) {
            stalled = 1;
            idle_until_interrupt(); /* the UDRE interrupt makes room */
        }
        tx_buf[tx_head] = data[i];
        tx_head = next;
        UCSR0B |= _BV(UDRIE0);
    }
    return stalled;
}

void uart_flush(void)
{
    while (tx_head != tx_tail)
        idle_until_interrupt();
    while (!(UCSR0A & _BV(TXC0)) && (UCSR0B & _BV(UDRIE0)))
        ;
}
