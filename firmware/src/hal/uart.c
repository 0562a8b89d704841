#include "hal/uart.h"
#include "hal/timer.h"
#include "telemetry.h" /* CMD_BODY_MAX: the receive buffer holds one command */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>

#if (F_CPU % (8UL * BAUD)) != 0
#error "BAUD is not exact at this F_CPU with U2X; pick one that divides F_CPU / 8"
#endif

#define TX_SIZE 256u /* a power of two; indices are uint8_t */
static uint8_t tx_buf[TX_SIZE];
static volatile uint8_t tx_head, tx_tail;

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
 * version saved eight. Empty ring: UDRIE off until uart_write queues more. */
ISR(USART0_UDRE_vect, ISR_NAKED)
{
    __asm volatile("push r24\n\t"
                   "in r24, __SREG__\n\t"
                   "push r24\n\t"
                   "push r30\n\t"
                   "push r31\n\t"
                   "lds r24, %[tail]\n\t"
                   "lds r30, %[head]\n\t"
                   "cp r24, r30\n\t"
                   "breq 1f\n\t"
                   "mov r30, r24\n\t"
                   "ldi r31, 0\n\t"
                   "subi r30, lo8(-(%[buf]))\n\t"
                   "sbci r31, hi8(-(%[buf]))\n\t"
                   "inc r24\n\t"
                   "sts %[tail], r24\n\t"
                   "ld r24, Z\n\t"
                   "sts %[udr], r24\n\t"
                   "rjmp 2f\n"
                   "1:\n\t"
                   "lds r24, %[ucsrb]\n\t"
                   "andi r24, lo8(%[no_udrie])\n\t"
                   "sts %[ucsrb], r24\n"
                   "2:\n\t"
                   "pop r31\n\t"
                   "pop r30\n\t"
                   "pop r24\n\t"
                   "out __SREG__, r24\n\t"
                   "pop r24\n\t"
                   "reti\n\t"
                   :
                   : [tail] "i"(&tx_tail), [head] "i"(&tx_head), [buf] "i"(tx_buf), [udr] "i"(_SFR_MEM_ADDR(UDR0)),
                     [ucsrb] "i"(_SFR_MEM_ADDR(UCSR0B)), [no_udrie] "n"(~_BV(UDRIE0)));
}

/* Copies as much as the ring has room for at a time, publishes the new
 * head once per copy and enables the interrupt once. */
uint8_t uart_write(const uint8_t *data, uint16_t n)
{
    uint8_t stalled = 0;
    uint8_t head = tx_head; /* only this function writes it */
    while (n) {
        uint8_t room = (uint8_t)(tx_tail - head - 1u); /* one slot stays empty */
        if (room == 0) {
            stalled = 1;
            idle_until_interrupt(); /* the UDRE interrupt makes room */
            continue;
        }
        if (room > n)
            room = (uint8_t)n;
        n = (uint16_t)(n - room);
        do {
            tx_buf[head] = *data++;
            head = (uint8_t)(head + 1);
        } while (--room);
        tx_head = head;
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
