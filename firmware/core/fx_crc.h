/* fx_crc.h - CRC-32 (IEEE 802.3, reflected 0xEDB88320; zlib-compatible:
 * fx_crc32(0, buf, n) == zlib.crc32(buf)). Chainable. */
#ifndef FX_CRC_H
#define FX_CRC_H

#include <stddef.h>
#include <stdint.h>

uint32_t fx_crc32(uint32_t crc, const void *buf, size_t len);

#endif /* FX_CRC_H */
