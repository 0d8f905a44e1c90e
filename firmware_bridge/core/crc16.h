/* CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, xorout 0.
 * Check value of ASCII "123456789" is 0x29B1 (PROTOCOL.md, "Framing"). */
#ifndef BRIDGE_CRC16_H
#define BRIDGE_CRC16_H

#include <stddef.h>
#include <stdint.h>

#define CRC16_INIT 0xFFFFu

/* Fold one byte into a running CRC. */
uint16_t crc16_update(uint16_t crc, uint8_t byte);

/* CRC of a whole buffer, starting from CRC16_INIT. */
uint16_t crc16(const uint8_t *data, size_t len);

#endif
