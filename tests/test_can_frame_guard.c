/* Sealing and checking of CAN frames: identifier, DLC, CRC and alive counter, and the
 * reject counters. */
#include "test_support.h"

#include <string.h>

#include "can_crc8.h"
#include "can_frame_guard.h"

static hal_can_frame_t sealed(uint32_t id, uint8_t counter)
{
    hal_can_frame_t frame;
    memset(&frame, 0, sizeof frame);
    frame.id = id;
    frame.dlc = 8;
    for (uint8_t i = 0; i < 6; i++) {
        frame.data[i] = (uint8_t)(0x11u * (i + 1u));
    }
    frame.data[6] = (uint8_t)(0xa0u | counter);
    can_frame_seal(&frame);
    return frame;
}

static void test_seal_writes_crc_of_id_and_payload(void **state)
{
    (void)state;
    hal_can_frame_t frame = sealed(0x101u, 5);
    assert_int_equal(frame.data[7], can_crc8_frame(0x101u, frame.data));
    assert_true(can_frame_crc_ok(&frame));
    /* The counter is the low nibble of byte 6; the high nibble is not part of it. */
    assert_int_equal(can_frame_counter(&frame), 5);
    frame.data[3] ^= 0x40u;
    assert_false(can_frame_crc_ok(&frame));
}

static void test_counter_next_wraps(void **state)
{
    (void)state;
    assert_int_equal(can_counter_next(0), 1);
    assert_int_equal(can_counter_next(14), 15);
    assert_int_equal(can_counter_next(15), 0);
    assert_int_equal(can_counter_next(0xf7u), 8);
}

static void test_identifier_then_length_then_crc(void **state)
{
    (void)state;
    can_counter_channel_t channel;
    can_counter_channel_init(&channel, 0x100u, 7);

    hal_can_frame_t frame = sealed(0x101u, 1);
    assert_int_equal(can_frame_check(&channel, &frame), CAN_REJECT_UNKNOWN_ID);
    /* An extended identifier whose low 11 bits match is still not ours. */
    frame = sealed(0x100u, 1);
    frame.id = 0x1000100u;
    assert_int_equal(can_frame_check(&channel, &frame), CAN_REJECT_UNKNOWN_ID);

    frame = sealed(0x100u, 1);
    frame.dlc = 7;
    assert_int_equal(can_frame_check(&channel, &frame), CAN_REJECT_BAD_DLC);
    frame.dlc = 0;
    assert_int_equal(can_frame_check(&channel, &frame), CAN_REJECT_BAD_DLC);
    frame.dlc = 9;
    assert_int_equal(can_frame_check(&channel, &frame), CAN_REJECT_BAD_DLC);

    frame = sealed(0x100u, 1);
    frame.data[7] ^= 0x01u;
    assert_int_equal(can_frame_check(&channel, &frame), CAN_REJECT_BAD_CRC);
    frame = sealed(0x100u, 1);
    frame.data[0] ^= 0x80u;
    assert_int_equal(can_frame_check(&channel, &frame), CAN_REJECT_BAD_CRC);
    /* A frame sealed for another identifier fails here even if a filter let it through. */
    frame = sealed(0x101u, 1);
    frame.id = 0x100u;
    assert_int_equal(can_frame_check(&channel, &frame), CAN_REJECT_BAD_CRC);

    /* None of those touched the counter history: the first good frame is taken. */
    assert_false(channel.synced);
    frame = sealed(0x100u, 1);
    assert_int_equal(can_frame_check(&channel, &frame), CAN_REJECT_NONE);
}

static void test_counter_steps(void **state)
{
    (void)state;
    can_counter_channel_t channel;
    can_counter_channel_init(&channel, 0x100u, 7);
    hal_can_frame_t frame = sealed(0x100u, 12);
    assert_int_equal(can_frame_check(&channel, &frame), CAN_REJECT_NONE);
    /* Repeated: rejected, and the history stays, so the frame after is judged from 12. */
    assert_int_equal(can_frame_check(&channel, &frame), CAN_REJECT_COUNTER_REPEATED);
    assert_int_equal(can_frame_check(&channel, &frame), CAN_REJECT_COUNTER_REPEATED);
    frame = sealed(0x100u, 13);
    assert_int_equal(can_frame_check(&channel, &frame), CAN_REJECT_NONE);
    /* Through the wrap: 13 -> 15 -> 0 -> 6 (steps 2, 1, 6 within 7). */
    frame = sealed(0x100u, 15);
    assert_int_equal(can_frame_check(&channel, &frame), CAN_REJECT_NONE);
    frame = sealed(0x100u, 0);
    assert_int_equal(can_frame_check(&channel, &frame), CAN_REJECT_NONE);
    frame = sealed(0x100u, 6);
    assert_int_equal(can_frame_check(&channel, &frame), CAN_REJECT_NONE);
    /* Step 7 is the most allowed. */
    frame = sealed(0x100u, 13);
    assert_int_equal(can_frame_check(&channel, &frame), CAN_REJECT_NONE);
    /* Step 8: too far, or a step back; rejected, and the channel follows it. */
    frame = sealed(0x100u, 5);
    assert_int_equal(can_frame_check(&channel, &frame), CAN_REJECT_COUNTER_JUMP);
    assert_int_equal(channel.last_counter, 5);
    frame = sealed(0x100u, 6);
    assert_int_equal(can_frame_check(&channel, &frame), CAN_REJECT_NONE);
    /* One step back (15 steps forward). */
    frame = sealed(0x100u, 5);
    assert_int_equal(can_frame_check(&channel, &frame), CAN_REJECT_COUNTER_JUMP);
}

static void test_bad_crc_leaves_the_history(void **state)
{
    (void)state;
    can_counter_channel_t channel;
    can_counter_channel_init(&channel, 0x080u, 15);
    hal_can_frame_t frame = sealed(0x080u, 3);
    assert_int_equal(can_frame_check(&channel, &frame), CAN_REJECT_NONE);
    frame = sealed(0x080u, 4);
    frame.data[2] ^= 0x10u;
    assert_int_equal(can_frame_check(&channel, &frame), CAN_REJECT_BAD_CRC);
    frame = sealed(0x080u, 4);
    assert_int_equal(can_frame_check(&channel, &frame), CAN_REJECT_NONE);
    /* With max_step 15 every new counter passes: 4 -> 3 is 15 steps. */
    frame = sealed(0x080u, 3);
    assert_int_equal(can_frame_check(&channel, &frame), CAN_REJECT_NONE);
}

static void test_resync_and_step_limits(void **state)
{
    (void)state;
    can_counter_channel_t channel;
    can_counter_channel_init(&channel, 0x100u, 0);
    assert_int_equal(channel.max_step, 1);
    can_counter_channel_init(&channel, 0x100u, 200);
    assert_int_equal(channel.max_step, 15);

    can_counter_channel_init(&channel, 0x100u, 1);
    hal_can_frame_t frame = sealed(0x100u, 9);
    assert_int_equal(can_frame_check(&channel, &frame), CAN_REJECT_NONE);
    frame = sealed(0x100u, 11);
    assert_int_equal(can_frame_check(&channel, &frame), CAN_REJECT_COUNTER_JUMP);
    /* After a resync even the same counter again is taken as the first. */
    can_counter_channel_resync(&channel);
    assert_int_equal(can_frame_check(&channel, &frame), CAN_REJECT_NONE);
    frame = sealed(0x100u, 12);
    assert_int_equal(can_frame_check(&channel, &frame), CAN_REJECT_NONE);
}

static void test_reject_counters(void **state)
{
    (void)state;
    can_reject_counters_t counters;
    can_reject_counters_clear(&counters);
    can_reject_counters_add(&counters, CAN_REJECT_NONE);
    can_reject_counters_add(&counters, CAN_REJECT_COUNT);
    can_reject_counters_add(&counters, (can_reject_t)99);
    assert_int_equal(can_reject_counters_frames(&counters), 0);

    can_reject_counters_add(&counters, CAN_REJECT_BAD_CRC);
    can_reject_counters_add(&counters, CAN_REJECT_BAD_CRC);
    can_reject_counters_add(&counters, CAN_REJECT_BAD_DLC);
    can_reject_counters_add(&counters, CAN_REJECT_ORPHAN_HALF);
    assert_int_equal(counters.count[CAN_REJECT_BAD_CRC], 2);
    assert_int_equal(counters.count[CAN_REJECT_ORPHAN_HALF], 1);
    /* Orphans were accepted frames: not in the rejected-frames total. */
    assert_int_equal(can_reject_counters_frames(&counters), 3);

    counters.count[CAN_REJECT_UNKNOWN_ID] = UINT32_MAX - 1u;
    can_reject_counters_add(&counters, CAN_REJECT_UNKNOWN_ID);
    can_reject_counters_add(&counters, CAN_REJECT_UNKNOWN_ID);
    assert_true(counters.count[CAN_REJECT_UNKNOWN_ID] == UINT32_MAX);
    assert_true(can_reject_counters_frames(&counters) == UINT32_MAX);
}

static void test_reject_names(void **state)
{
    (void)state;
    assert_string_equal(can_reject_name(CAN_REJECT_NONE), "none");
    assert_string_equal(can_reject_name(CAN_REJECT_UNKNOWN_ID), "unknown_id");
    assert_string_equal(can_reject_name(CAN_REJECT_BAD_DLC), "bad_dlc");
    assert_string_equal(can_reject_name(CAN_REJECT_BAD_CRC), "bad_crc");
    assert_string_equal(can_reject_name(CAN_REJECT_COUNTER_REPEATED), "counter_repeated");
    assert_string_equal(can_reject_name(CAN_REJECT_COUNTER_JUMP), "counter_jump");
    assert_string_equal(can_reject_name(CAN_REJECT_OUT_OF_RANGE), "out_of_range");
    assert_string_equal(can_reject_name(CAN_REJECT_ORPHAN_HALF), "orphan_half");
    assert_string_equal(can_reject_name(CAN_REJECT_COUNT), "invalid");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_seal_writes_crc_of_id_and_payload),
        cmocka_unit_test(test_counter_next_wraps),
        cmocka_unit_test(test_identifier_then_length_then_crc),
        cmocka_unit_test(test_counter_steps),
        cmocka_unit_test(test_bad_crc_leaves_the_history),
        cmocka_unit_test(test_resync_and_step_limits),
        cmocka_unit_test(test_reject_counters),
        cmocka_unit_test(test_reject_names),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
