/* CRC-32 (IEEE 802.3, reflected 0xEDB88320, as zlib.crc32) over the exported weights. */
#ifndef FFM_CRC32_H
#define FFM_CRC32_H

#include <stddef.h>
#include <stdint.h>

/* Start with crc = 0; feed chunks in order. */
uint32_t ffm_crc32_bytes(uint32_t crc, const unsigned char *p, size_t n);
/* Feeds each float as its 4 IEEE-754 bytes, little-endian, whatever the host's byte order:
 * the checksum the exporter computed on x86 then also holds on a big-endian target. */
uint32_t ffm_crc32_floats(uint32_t crc, const float *x, size_t n);

#endif
