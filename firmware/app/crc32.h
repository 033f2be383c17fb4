/* CRC-32 (IEEE 802.3: reflected polynomial 0xEDB88320, initial value and final xor
 * 0xFFFFFFFF; check value of "123456789" is 0xCBF43926), for the stored settings. */
#ifndef ARMPOSE_CRC32_H
#define ARMPOSE_CRC32_H

#include <stddef.h>
#include <stdint.h>

#define CRC32_INITIAL 0u

/* Continues a CRC over more bytes: crc32_update(crc32_update(0, a), b) == crc of a then b. */
uint32_t crc32_update(uint32_t crc, const void *data, size_t size);

#endif
