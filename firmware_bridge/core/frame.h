/* Frames of the gimbalkit bridge wire protocol v1 (firmware_bridge/PROTOCOL.md):
 *   wire = COBS(header | payload | crc16) 0x00
 * with an 8-byte little-endian header (magic, type, seq, t_us) and a
 * CRC-16/CCITT-FALSE over header and payload, sent low byte first. */
#ifndef BRIDGE_FRAME_H
#define BRIDGE_FRAME_H

#include <stddef.h>
#include <stdint.h>

#define FRAME_MAGIC        0xA1u  /* 0xA = protocol, 1 = version */
#define FRAME_HEADER_LEN   8u
#define FRAME_CRC_LEN      2u
#define FRAME_PAYLOAD_MAX  22u    /* STATUS */
#define FRAME_BODY_MIN     (FRAME_HEADER_LEN + FRAME_CRC_LEN)
#define FRAME_BODY_MAX     (FRAME_HEADER_LEN + FRAME_PAYLOAD_MAX + FRAME_CRC_LEN)
/* COBS adds one byte to a body of at most 254 bytes, plus the 0x00 delimiter. */
#define FRAME_WIRE_LEN(payload_len) (FRAME_BODY_MIN + (payload_len) + 2u)
#define FRAME_WIRE_MAX     (FRAME_BODY_MAX + 2u)
/* A receiver drops any frame longer than this before its delimiter. */
#define FRAME_RX_LIMIT     64u

/* Frame types. */
enum {
    FRAME_SAMPLE6        = 0x01,
    FRAME_SAMPLE9        = 0x02,
    FRAME_INFO           = 0x10,
    FRAME_STATUS         = 0x11,
    FRAME_SET_RATE       = 0x20,
    FRAME_REQUEST_INFO   = 0x21,
    FRAME_SET_SERVOS     = 0x22,
    FRAME_REQUEST_STATUS = 0x23,
    FRAME_ACK            = 0x30
};

/* Payload sizes, bytes. */
#define SAMPLE6_LEN 14u
#define SAMPLE9_LEN 20u
#define INFO_LEN    16u
#define STATUS_LEN  22u
#define ACK_LEN      4u

/* Result of decoding; the names follow the vector file's ERROR field. */
typedef enum {
    FRAME_OK = 0,
    FRAME_PENDING,     /* receiver: no delimiter yet */
    FRAME_EMPTY,       /* receiver: 0x00 with nothing before it (resync filler) */
    FRAME_ERR_CRC,
    FRAME_ERR_COBS,
    FRAME_ERR_SHORT,   /* body under FRAME_BODY_MIN bytes */
    FRAME_ERR_MAGIC,
    FRAME_ERR_LENGTH,  /* payload length wrong for its type */
    FRAME_ERR_LONG     /* over FRAME_RX_LIMIT bytes before the delimiter */
} frame_status_t;

typedef struct {
    uint8_t  type;
    uint16_t seq;
    uint32_t t_us;                     /* sender's clock, µs */
    uint8_t  len;                      /* payload bytes */
    uint8_t  payload[FRAME_PAYLOAD_MAX];
} bridge_frame_t;

/* Streaming receiver: feed it one wire byte at a time. */
typedef struct {
    uint8_t buf[FRAME_RX_LIMIT];
    uint8_t n;
    uint8_t overflow;                  /* more than FRAME_RX_LIMIT bytes seen */
} frame_rx_t;

/* Expected payload length of a known type, or -1 for an unknown type. */
int frame_payload_len(uint8_t type);

/* Encode a frame into wire (room for FRAME_WIRE_MAX bytes), delimiter
 * included. Returns the wire length, or 0 when len > FRAME_PAYLOAD_MAX. */
size_t frame_encode(uint8_t type, uint16_t seq, uint32_t t_us,
                    const uint8_t *payload, uint8_t len, uint8_t *wire);

/* Decode one frame's wire bytes without its delimiter. *out is filled on
 * FRAME_OK and on FRAME_ERR_LENGTH (payload cut to FRAME_PAYLOAD_MAX), so a
 * device can still answer a wrong-length command with ACK result 2. */
frame_status_t frame_decode(const uint8_t *wire, size_t len, bridge_frame_t *out);

void frame_rx_init(frame_rx_t *rx);

/* Push one byte. Returns FRAME_PENDING until a delimiter arrives, then the
 * result of decoding what came before it (and *out on FRAME_OK). */
frame_status_t frame_rx_push(frame_rx_t *rx, uint8_t byte, bridge_frame_t *out);

/* Short lowercase name of a status, as in the vector file ("crc", "cobs", ...). */
const char *frame_status_name(frame_status_t status);

/* Little-endian field helpers. */
static inline void put_u16le(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
}
static inline void put_u32le(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
    p[2] = (uint8_t)(v >> 16);
    p[3] = (uint8_t)(v >> 24);
}
static inline uint16_t get_u16le(const uint8_t *p)
{
    return (uint16_t)(p[0] | ((uint16_t)p[1] << 8));
}
static inline uint32_t get_u32le(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) |
           ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

#endif
