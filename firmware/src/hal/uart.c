#include "hal/uart.h"
#include "hal/timer.h"
#include "telemetry.h" /* CMD_BODY_MAX: the receive buffer holds one command */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>

#if (F_CPU % (8UL * BAUD)) != 0
#error "BAUD is not exact at this F_CPU with U2X; pick one that divides F_CPU / 8"
#endif

/* Transmit: a frame leaves from the buffer it was encoded in, with no copy
 * into a ring. Two buffers: one on the line (tx_ptr up to tx_end, while
 * UDRIE is on) and one queued behind it (tx_next up to tx_next_end; 0:
 * none) or free. So a frame right behind another (the State frame after
 * its tick's) is queued at once instead of waiting for room. */
static uint8_t tx_bufs[2][UART_TX_BUF];
static uint8_t *volatile tx_ptr;
static uint8_t *volatile tx_end;
static uint8_t *volatile tx_next;
static uint8_t *volatile tx_next_end;

/* One whole host command fits between two polls of the main loop: the
 * largest, SetConfig, is 326 bytes on the line (type, the 320-byte body and
 * the CRC, COBS-encoded, the delimiter), with room for a StartCalibration or
 * Reset behind it. */
#define RX_SIZE 384u
_Static_assert(RX_SIZE >= 1u + CMD_BODY_MAX + 2u + 2u + 1u + 32u, "a SetConfig and a short command fit");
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
    uint16_t next = (uint16_t)(rx_head + 1u);
    if (next == RX_SIZE)
        next = 0;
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
        rx_tail = (uint16_t)(tail + 1u == RX_SIZE ? 0u : tail + 1u);
    }
    return 1;
}

/* One interrupt per byte sent (the USART has no FIFO beyond UDR): the
 * handler is written out so that it saves only the three registers it
 * uses and SREG, about 45 cycles with the vector, where the compiler's
 * version saved eight. At the end of a buffer it goes on with the queued
 * one, or turns UDRIE off (nothing left to send). */
ISR(USART0_UDRE_vect, ISR_NAKED)
{
    __asm volatile("push r24\n\t"
                   "in r24, __SREG__\n\t"
                   "push r24\n\t"
                   "push r30\n\t"
                   "push r31\n\t"
                   "lds r30, %[ptr]\n\t"
                   "lds r31, %[ptr]+1\n\t"
                   "ld r24, Z+\n\t"
                   "sts %[udr], r24\n\t"
                   "lds r24, %[end]\n\t"
                   "cp r30, r24\n\t"
                   "lds r24, %[end]+1\n\t"
                   "cpc r31, r24\n\t"
                   "breq 1f\n\t"
                   "sts %[ptr], r30\n\t"
                   "sts %[ptr]+1, r31\n\t"
                   "rjmp 3f\n"
                   "1:\n\t"
                   "lds r30, %[next]\n\t"
                   "lds r31, %[next]+1\n\t"
                   "mov r24, r30\n\t"
                   "or r24, r31\n\t"
                   "breq 2f\n\t"
                   "sts %[ptr], r30\n\t"
                   "sts %[ptr]+1, r31\n\t"
                   "lds r24, %[nend]\n\t"
                   "sts %[end], r24\n\t"
                   "lds r24, %[nend]+1\n\t"
                   "sts %[end]+1, r24\n\t"
                   "ldi r24, 0\n\t"
                   "sts %[next], r24\n\t"
                   "sts %[next]+1, r24\n\t"
                   "rjmp 3f\n"
                   "2:\n\t"
                   "lds r24, %[ucsrb]\n\t"
                   "andi r24, lo8(%[no_udrie])\n\t"
                   "sts %[ucsrb], r24\n"
                   "3:\n\t"
                   "pop r31\n\t"
                   "pop r30\n\t"
                   "pop r24\n\t"
                   "out __SREG__, r24\n\t"
                   "pop r24\n\t"
                   "reti\n\t"
                   :
                   : [ptr] "i"(&tx_ptr), [end] "i"(&tx_end), [next] "i"(&tx_next), [nend] "i"(&tx_next_end),
                     [udr] "i"(_SFR_MEM_ADDR(UDR0)), [ucsrb] "i"(_SFR_MEM_ADDR(UCSR0B)), [no_udrie] "n"(~_BV(UDRIE0)));
}

/* Buffer k is on the line or queued (interrupts off). */
static uint8_t tx_busy(uint8_t k)
{
    if (!(UCSR0B & _BV(UDRIE0)))
        return 0;
    const uint8_t *b = tx_bufs[k];
    return (tx_ptr >= b && tx_ptr < b + UART_TX_BUF) || tx_next == b;
}

uint8_t *uart_tx_acquire(uint8_t *stalled)
{
    for (;;) {
        cli();
        for (uint8_t k = 0; k < 2; k++) {
            if (!tx_busy(k)) {
                sei();
                return tx_bufs[k];
            }
        }
        sei();
        *stalled = 1;
        idle_until_interrupt(); /* the UDRE interrupt finishes the buffer on the line */
    }
}

void uart_tx_send(uint8_t *buf, uint16_t n)
{
    if (n == 0)
        return;
    cli();
    if (!(UCSR0B & _BV(UDRIE0))) {
        tx_ptr = buf;
        tx_end = buf + n;
        UCSR0B |= _BV(UDRIE0);
    } else { /* buf was free, so nothing is queued: the other buffer is on the line */
        tx_next = buf;
        tx_next_end = buf + n;
    }
    sei();
}

uint8_t uart_write(const uint8_t *data, uint16_t n)
{
    uint8_t stalled = 0;
    while (n) {
        uint8_t *b = uart_tx_acquire(&stalled);
        uint16_t m = n < UART_TX_BUF ? n : UART_TX_BUF;
        for (uint16_t i = 0; i < m; i++)
            b[i] = data[i];
        uart_tx_send(b, m);
        data += m;
        n = (uint16_t)(n - m);
    }
    return stalled;
}

void uart_flush(void)
{
    while (UCSR0B & _BV(UDRIE0))
        idle_until_interrupt();
}
