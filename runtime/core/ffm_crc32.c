#include "ffm_crc32.h"

#include <string.h>

static uint32_t step(uint32_t c_in, unsigned char b)
{
    /* Nibble table: 64 bytes of rodata instead of 1 KiB, fast enough for a start-up check. */
    static const uint32_t nibble[16] = {
        0x00000000u, 0x1DB71064u, 0x3B6E20C8u, 0x26D930ACu, 0x76DC4190u, 0x6B6B51F4u, 0x4DB26158u, 0x5005713Cu,
        0xEDB88320u, 0xF00F9344u, 0xD6D6A3E8u, 0xCB61B38Cu, 0x9B64C2B0u, 0x86D3D2D4u, 0xA00AE278u, 0xBDBDF21Cu,
    };
    uint32_t c = c_in ^ (uint32_t)b;
    c = (c >> 4) ^ nibble[c & 15u];
    c = (c >> 4) ^ nibble[c & 15u];
    return c;
}

uint32_t ffm_crc32_bytes(uint32_t crc, const unsigned char *p, size_t n)
{
    uint32_t c = ~crc;
    if (p != NULL) {
        size_t i;
        for (i = 0; i < n; i++) {
            c = step(c, p[i]);
        }
    }
    return (p != NULL) ? ~c : crc;
}

uint32_t ffm_crc32_floats(uint32_t crc, const float *x, size_t n)
{
    uint32_t c = ~crc;
    if (x != NULL) {
        uint32_t u;
        size_t i;
        for (i = 0; i < n; i++) {
            (void)memcpy(&u, &x[i], sizeof u);
            c = step(c, (unsigned char)(u & 0xFFu));
            c = step(c, (unsigned char)((u >> 8) & 0xFFu));
            c = step(c, (unsigned char)((u >> 16) & 0xFFu));
            c = step(c, (unsigned char)(u >> 24));
        }
    }
    return (x != NULL) ? ~c : crc;
}
