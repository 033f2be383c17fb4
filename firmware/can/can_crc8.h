/* CRC-8 SAE J1850 (poly 0x1D, init 0xFF, final xor 0xFF, not reflected; check value of
 * "123456789" is 0x4B), the checksum of every armpose CAN frame (firmware/can/armpose.dbc).
 *
 * A frame's CRC covers its 11-bit identifier as two bytes, high byte first, and then data
 * bytes 0..6: including the identifier means a frame that a bit error moves to another
 * identifier is still caught, which the bus's own CRC cannot say about a receiver's filter. */
#ifndef ARMPOSE_CAN_CRC8_H
#define ARMPOSE_CAN_CRC8_H

#include <stddef.h>
#include <stdint.h>

#define CAN_CRC8_CHECK_VALUE 0x4bu /* of the nine bytes "123456789" */
#define CAN_CRC8_PAYLOAD_BYTES 7u  /* data bytes covered; byte 7 holds the CRC */

/* The byte-wise lookup table of the polynomial (exposed for its test). */
extern const uint8_t can_crc8_table[256];

/* Over `length` bytes of `data` (none when length is 0: the result is 0x00). */
uint8_t can_crc8(const uint8_t *data, size_t length);
/* The protocol's CRC: identifier (low 11 bits) high byte, low byte, then data[0..6]. */
uint8_t can_crc8_frame(uint32_t id, const uint8_t data[CAN_CRC8_PAYLOAD_BYTES]);

#endif
