#include "cobs.h"

size_t cobs_encode(const uint8_t *in, size_t len, uint8_t *out)
{
    size_t code_at = 0;   /* where the current block's code byte goes */
    size_t o = 1;
    uint8_t code = 1;     /* 1 + number of non-zero bytes in the block so far */

    for (size_t i = 0; i < len; i++) {
        if (in[i] == 0) {
            out[code_at] = code;
            code_at = o++;
            code = 1;
        } else {
            out[o++] = in[i];
            code++;
            if (code == 0xFF) {          /* a full block of 254 data bytes */
                out[code_at] = code;
                code_at = o++;
                code = 1;
            }
        }
    }
    out[code_at] = code;
    return o;
}

int cobs_decode(const uint8_t *in, size_t len, uint8_t *out)
{
    size_t i = 0, o = 0;

    while (i < len) {
        uint8_t code = in[i++];
        if (code == 0)
            return -1;
        for (uint8_t k = 1; k < code; k++) {
            if (i >= len || in[i] == 0)
                return -1;               /* block runs past the end */
            out[o++] = in[i++];
        }
        /* A block shorter than 254 data bytes implies a zero after it, except
         * at the very end of the frame. */
        if (code != 0xFF && i < len)
            out[o++] = 0;
    }
    return (int)o;
}
