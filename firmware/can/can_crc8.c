#include "can_crc8.h"

#include "hal_can.h"

#define CRC8_POLY 0x1du
#define CRC8_INIT 0xffu
#define CRC8_XOR_OUT 0xffu

/* Bitwise rather than a 256-byte table: nine bytes per frame at a few kHz cost far less than
 * the table's flash, and there is no table to keep right. */
static uint8_t crc8_update(uint8_t crc, const uint8_t *data, size_t length)
{
    for (size_t i = 0; i < length; i++) {
        crc = (uint8_t)(crc ^ data[i]);
        for (int bit = 0; bit < 8; bit++) {
            unsigned shifted = (unsigned)crc << 1;
            crc = (uint8_t)((crc & 0x80u) ? shifted ^ CRC8_POLY : shifted);
        }
    }
    return crc;
}

uint8_t can_crc8(const uint8_t *data, size_t length)
{
    return (uint8_t)(crc8_update(CRC8_INIT, data, length) ^ CRC8_XOR_OUT);
}

uint8_t can_crc8_frame(uint32_t id, const uint8_t data[CAN_CRC8_PAYLOAD_BYTES])
{
    uint32_t standard = id & HAL_CAN_STANDARD_ID_MASK;
    uint8_t id_bytes[2] = {(uint8_t)(standard >> 8), (uint8_t)(standard & 0xffu)};
    uint8_t crc = crc8_update(CRC8_INIT, id_bytes, sizeof id_bytes);
    crc = crc8_update(crc, data, CAN_CRC8_PAYLOAD_BYTES);
    return (uint8_t)(crc ^ CRC8_XOR_OUT);
}
