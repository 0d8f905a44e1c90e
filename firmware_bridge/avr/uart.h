/* USART0 with an interrupt-driven TX ring and an RX ring. */
#ifndef BRIDGE_UART_H
#define BRIDGE_UART_H

#include <stdint.h>

#define UART_TX_RING 128u  /* bytes, power of two: ~4 SAMPLE6 frames of headroom */
#define UART_RX_RING 64u   /* bytes, power of two: five host commands waiting their turn */

/* 8N1 at baud (bit/s), double speed (U2X0): UBRR = F_CPU / (8 baud) - 1. */
void uart_init(uint32_t baud);

/* Queue a whole frame, or nothing: returns 0 when the ring lacks room. */
uint8_t uart_send(const uint8_t *data, uint8_t len);

/* Bytes uart_send can take now. */
uint8_t uart_tx_free(void);

/* 1 when a received byte is waiting. */
uint8_t uart_rx_pending(void);

/* Pop one received byte into *byte; returns 0 when none is waiting. */
uint8_t uart_rx_pop(uint8_t *byte);

#endif
