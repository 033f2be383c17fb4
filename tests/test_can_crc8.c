/* CRC-8 SAE J1850 of the CAN frames: reference vectors from the AUTOSAR CRC library
 * specification (SWS_CRC, CRC8 SAE J1850 table) and the frame layout of the protocol. */
#include "test_support.h"

#include <string.h>

#include "can_crc8.h"

static void test_check_value(void **state)
{
    (void)state;
    const uint8_t text[] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
    assert_int_equal(can_crc8(text, sizeof text), CAN_CRC8_CHECK_VALUE);
    assert_int_equal(can_crc8(text, sizeof text), 0x4b);
}

/* The table against the polynomial itself: each entry shifted through 0x1D bit by bit. */
static void test_table_is_the_polynomial(void **state)
{
    (void)state;
    for (unsigned b = 0; b < 256u; b++) {
        unsigned crc = b;
        for (int bit = 0; bit < 8; bit++) {
            crc = (crc & 0x80u) ? ((crc << 1) ^ 0x1du) & 0xffu : (crc << 1) & 0xffu;
        }
        assert_int_equal(can_crc8_table[b], crc);
    }
}

static void test_reference_vectors(void **state)
{
    (void)state;
    static const struct {
        uint8_t data[9];
        size_t length;
        uint8_t crc;
    } vectors[] = {
        {{0x00, 0x00, 0x00, 0x00}, 4, 0x59},
        {{0xf2, 0x01, 0x83}, 3, 0x37},
        {{0x0f, 0xaa, 0x00, 0x55}, 4, 0x79},
        {{0x00, 0xff, 0x55, 0x11}, 4, 0xb8},
        {{0x33, 0x22, 0x55, 0xaa, 0xbb, 0xcc, 0xdd, 0xee, 0xff}, 9, 0xcb},
        {{0x92, 0x6b, 0x55}, 3, 0x8c},
        {{0xff, 0xff, 0xff, 0xff}, 4, 0x74},
    };
    for (size_t i = 0; i < sizeof vectors / sizeof vectors[0]; i++) {
        assert_int_equal(can_crc8(vectors[i].data, vectors[i].length), vectors[i].crc);
    }
    /* Init and final xor cancel over no data. */
    assert_int_equal(can_crc8(NULL, 0), 0x00);
}

/* The identifier goes first, as two bytes, high byte first. */
static void test_frame_covers_identifier_then_seven_bytes(void **state)
{
    (void)state;
    const uint8_t data[7] = {0xff, 0x7f, 0x01, 0x80, 0x10, 0x27, 0x03};
    uint8_t joined[9] = {0x01, 0x00};
    memcpy(&joined[2], data, sizeof data);
    assert_int_equal(can_crc8_frame(0x100u, data), can_crc8(joined, sizeof joined));
    /* From an independent implementation (crccheck's Crc8SaeJ1850). */
    assert_int_equal(can_crc8_frame(0x100u, data), 0xa9);

    joined[0] = 0x07;
    joined[1] = 0xff;
    assert_int_equal(can_crc8_frame(0x7ffu, data), can_crc8(joined, sizeof joined));
    /* Only the 11 identifier bits count. */
    assert_int_equal(can_crc8_frame(0xf800u | 0x7ffu, data), can_crc8_frame(0x7ffu, data));
}

/* A CRC-8 with x^8 + x^4 + x^3 + x^2 + 1 detects every single-bit error: here in each of the
 * 11 identifier and 56 data bits of a frame. */
static void test_every_single_bit_error_is_detected(void **state)
{
    (void)state;
    const uint8_t data[7] = {0x12, 0x34, 0x56, 0x78, 0x9a, 0xbc, 0x0d};
    const uint32_t id = 0x181u;
    uint8_t good = can_crc8_frame(id, data);
    for (uint32_t bit = 0; bit < 11u; bit++) {
        assert_int_not_equal(can_crc8_frame(id ^ (1u << bit), data), good);
    }
    for (size_t byte = 0; byte < sizeof data; byte++) {
        for (unsigned bit = 0; bit < 8u; bit++) {
            uint8_t flipped[7];
            memcpy(flipped, data, sizeof data);
            flipped[byte] = (uint8_t)(flipped[byte] ^ (1u << bit));
            assert_int_not_equal(can_crc8_frame(id, flipped), good);
        }
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_check_value),
        cmocka_unit_test(test_table_is_the_polynomial),
        cmocka_unit_test(test_reference_vectors),
        cmocka_unit_test(test_frame_covers_identifier_then_seven_bytes),
        cmocka_unit_test(test_every_single_bit_error_is_detected),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
