#include "frame.h"

#include "cobs.h"
#include "crc16.h"

int frame_payload_len(uint8_t type)
{
    switch (type) {
    case FRAME_SAMPLE6:        return SAMPLE6_LEN;
    case FRAME_SAMPLE9:        return SAMPLE9_LEN;
    case FRAME_INFO:           return INFO_LEN;
    case FRAME_STATUS:         return STATUS_LEN;
    case FRAME_ACK:            return ACK_LEN;
    case FRAME_SET_RATE:       return 2;
    case FRAME_SET_SERVOS:     return 4;
    case FRAME_REQUEST_INFO:
    case FRAME_REQUEST_STATUS: return 0;
    default:                   return -1;
    }
}

size_t frame_encode(uint8_t type, uint16_t seq, uint32_t t_us,
                    const uint8_t *payload, uint8_t len, uint8_t *wire)
{
    uint8_t body[FRAME_BODY_MAX];

    if (len > FRAME_PAYLOAD_MAX)
        return 0;
    body[0] = FRAME_MAGIC;
    body[1] = type;
    put_u16le(&body[2], seq);
    put_u32le(&body[4], t_us);
    for (uint8_t i = 0; i < len; i++)
        body[FRAME_HEADER_LEN + i] = payload[i];
    uint8_t n = (uint8_t)(FRAME_HEADER_LEN + len);
    put_u16le(&body[n], crc16(body, n));
    n = (uint8_t)(n + FRAME_CRC_LEN);

    size_t w = cobs_encode(body, n, wire);
    wire[w++] = 0x00;
    return w;
}

frame_status_t frame_decode(const uint8_t *wire, size_t len, bridge_frame_t *out)
{
    uint8_t body[FRAME_RX_LIMIT];

    if (len > FRAME_RX_LIMIT)
        return FRAME_ERR_LONG;
    int n = cobs_decode(wire, len, body);
    if (n < 0)
        return FRAME_ERR_COBS;
    if ((size_t)n < FRAME_BODY_MIN)
        return FRAME_ERR_SHORT;
    /* Integrity first: a frame whose bytes were damaged is a CRC error,
     * whatever its damaged magic or length fields now say. */
    size_t covered = (size_t)n - FRAME_CRC_LEN;
    if (crc16(body, covered) != get_u16le(&body[covered]))
        return FRAME_ERR_CRC;
    if (body[0] != FRAME_MAGIC)
        return FRAME_ERR_MAGIC;
    size_t plen = covered - FRAME_HEADER_LEN;
    int want = frame_payload_len(body[1]);
    frame_status_t st = FRAME_OK;
    if (plen > FRAME_PAYLOAD_MAX || (want >= 0 && (size_t)want != plen))
        st = FRAME_ERR_LENGTH;
    if (plen > FRAME_PAYLOAD_MAX)
        plen = FRAME_PAYLOAD_MAX;

    /* Filled on FRAME_ERR_LENGTH too: the frame itself is intact, and the
     * device answers it with ACK result 2 (bad payload length). */
    out->type = body[1];
    out->seq = get_u16le(&body[2]);
    out->t_us = get_u32le(&body[4]);
    out->len = (uint8_t)plen;
    for (uint8_t i = 0; i < out->len; i++)
        out->payload[i] = body[FRAME_HEADER_LEN + i];
    return st;
}

void frame_rx_init(frame_rx_t *rx)
{
    rx->n = 0;
    rx->overflow = 0;
}

frame_status_t frame_rx_push(frame_rx_t *rx, uint8_t byte, bridge_frame_t *out)
{
    if (byte != 0x00) {
        if (rx->n < FRAME_RX_LIMIT)
            rx->buf[rx->n++] = byte;
        else
            rx->overflow = 1;
        return FRAME_PENDING;
    }
    frame_status_t st;
    if (rx->overflow)
        st = FRAME_ERR_LONG;
    else if (rx->n == 0)
        st = FRAME_EMPTY;
    else
        st = frame_decode(rx->buf, rx->n, out);
    frame_rx_init(rx);
    return st;
}

const char *frame_status_name(frame_status_t status)
{
    switch (status) {
    case FRAME_OK:         return "ok";
    case FRAME_PENDING:    return "pending";
    case FRAME_EMPTY:      return "empty";
    case FRAME_ERR_CRC:    return "crc";
    case FRAME_ERR_COBS:   return "cobs";
    case FRAME_ERR_SHORT:  return "short";
    case FRAME_ERR_MAGIC:  return "magic";
    case FRAME_ERR_LENGTH: return "length";
    case FRAME_ERR_LONG:   return "long";
    }
    return "?";
}
