/* Byte-wise CRC-16/CCITT-FALSE without a table. A 512-byte table would cost a
 * quarter of the ATmega328P's RAM (or flash reads), and the bit-at-a-time loop
 * costs ~90 cycles a byte on the AVR. This form folds a whole byte at once: with
 * x = the byte XOR the CRC's high byte, the eight shift-and-XOR steps of the
 * generator x^16 + x^12 + x^5 + 1 add x times x^12, x^5 and 1 to crc << 8, and
 * the part of x << 12 that lands back in the top byte is folded in first
 * (x ^= x >> 4; it cannot cascade again, since x >> 8 is 0). About 30 cycles a
 * byte, so encoding a 34-byte STATUS stays far inside the per-sample budget;
 * tests/test_core.c checks it against the bitwise definition for every CRC
 * value and byte. */
#include "crc16.h"

uint16_t crc16_update(uint16_t crc, uint8_t byte)
{
    uint8_t x = (uint8_t)((crc >> 8) ^ byte);
    x ^= (uint8_t)(x >> 4);
    return (uint16_t)((uint16_t)(crc << 8) ^ (uint16_t)((uint16_t)x << 12) ^
                      (uint16_t)((uint16_t)x << 5) ^ x);
}

uint16_t crc16(const uint8_t *data, size_t len)
{
    uint16_t crc = CRC16_INIT;
    for (size_t i = 0; i < len; i++)
        crc = crc16_update(crc, data[i]);
    return crc;
}
