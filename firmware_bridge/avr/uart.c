#include "uart.h"

#include <avr/interrupt.h>
#include <avr/io.h>

#include "board.h"

static volatile uint8_t tx_buf[UART_TX_RING];
static volatile uint8_t tx_head, tx_tail;   /* head: next write (main), tail: next send (ISR) */
static volatile uint8_t rx_buf[UART_RX_RING];
static volatile uint8_t rx_head, rx_tail;

void uart_init(uint32_t baud)
{
    /* Double speed halves the divider so 16 MHz hits 500 k and 1 Mbaud exactly
     * (ATmega328P datasheet §20.3.1, Table 20-1). */
    uint16_t ubrr = (uint16_t)((F_CPU + 4UL * baud) / (8UL * baud) - 1UL);
    UBRR0H = (uint8_t)(ubrr >> 8);
    UBRR0L = (uint8_t)ubrr;
    UCSR0A = _BV(U2X0);
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);          /* 8 data bits, no parity, 1 stop */
    UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
}

uint8_t uart_tx_free(void)
{
    uint8_t used = (uint8_t)(tx_head - tx_tail) & (UART_TX_RING - 1u);
    /* One slot stays empty so head == tail means "empty". */
    return (uint8_t)(UART_TX_RING - 1u - used);
}

uint8_t uart_send(const uint8_t *data, uint8_t len)
{
    uint8_t head = tx_head;
    if (uart_tx_free() < len)
        return 0;
    for (uint8_t i = 0; i < len; i++) {
        tx_buf[head] = data[i];
        head = (uint8_t)(head + 1u) & (UART_TX_RING - 1u);
    }
    tx_head = head;
    UCSR0B |= _BV(UDRIE0);                       /* the UDRE ISR drains the ring */
    return 1;
}

uint8_t uart_rx_pending(void)
{
    return rx_tail != rx_head;
}

uint8_t uart_rx_pop(uint8_t *byte)
{
    uint8_t tail = rx_tail;
    if (tail == rx_head)
        return 0;
    *byte = rx_buf[tail];
    rx_tail = (uint8_t)(tail + 1u) & (UART_RX_RING - 1u);
    return 1;
}

ISR(USART_UDRE_vect)
{
    uint8_t tail = tx_tail;
    if (tail == tx_head) {
        UCSR0B &= (uint8_t)~_BV(UDRIE0);         /* ring empty: stop the interrupt */
        return;
    }
    UDR0 = tx_buf[tail];
    tx_tail = (uint8_t)(tail + 1u) & (UART_TX_RING - 1u);
}

ISR(USART_RX_vect)
{
    uint8_t flags = UCSR0A;                      /* read before UDR0 (datasheet §20.7.1) */
    uint8_t byte = UDR0;
    uint8_t next = (uint8_t)(rx_head + 1u) & (UART_RX_RING - 1u);
    /* A damaged or dropped byte makes its frame fail COBS or CRC, which is
     * where it is counted (STATUS.rx_errors). A byte with a framing error is
     * garbage: treat it as a delimiter so the damaged frame ends here and the
     * receiver resynchronises at once. */
    if (flags & _BV(FE0))
        byte = 0x00;
    if (next == rx_tail)
        return;                                  /* ring full: drop the byte */
    rx_buf[rx_head] = byte;
    rx_head = next;
}
