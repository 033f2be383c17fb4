/* The board's receive path: routing, events and the reject counters by reason. */
#include "test_support.h"

#include <string.h>

#include "generated/armpose_can.h"
#include "can_receiver.h"

static hal_can_frame_t sealed(uint32_t id, const uint8_t payload[6], uint8_t counter)
{
    hal_can_frame_t frame;
    memset(&frame, 0, sizeof frame);
    frame.id = id;
    frame.dlc = 8;
    memcpy(frame.data, payload, 6);
    frame.data[6] = counter;
    can_frame_seal(&frame);
    return frame;
}

static void test_filters(void **state)
{
    (void)state;
    hal_can_filter_t filters[CAN_RECEIVER_FILTERS];
    can_receiver_filters(filters);
    const uint32_t ids[CAN_RECEIVER_FILTERS] = {0x100u, 0x101u, 0x080u};
    for (uint32_t i = 0; i < CAN_RECEIVER_FILTERS; i++) {
        assert_int_equal(filters[i].id, ids[i]);
        assert_int_equal(filters[i].mask, 0x7ffu);
    }
}

static void test_events_and_counters(void **state)
{
    (void)state;
    can_receiver_t rx;
    can_receiver_init(&rx);
    hand_pose_t pose;
    can_config_request_t request;
    memset(&pose, 0, sizeof pose);
    memset(&request, 0, sizeof request);
    const uint8_t zero[6] = {0};
    /* A wrist of 20 LSB in x (1 mm). */
    const uint8_t wrist[6] = {20, 0, 0, 0, 0, 0};

    hal_can_frame_t w1 = sealed(0x100u, wrist, 1), o1 = sealed(0x101u, zero, 1);
    assert_int_equal(can_receiver_process(&rx, &w1, &pose, &request), CAN_RECEIVER_NOTHING);
    assert_int_equal(can_receiver_process(&rx, &o1, &pose, &request), CAN_RECEIVER_HAND_POSE);
    assert_int_equal(pose.counter, 1);
    assert_near(pose.wrist_m.x, 0.001f, 1e-9f);
    assert_quat_near(pose.hand, QUAT_IDENTITY, 0.0f);

    /* Config: a Read of parameter 5 (PostureRate). */
    const uint8_t read[6] = {ARMPOSE_CAN_CONFIG_REQUEST_OPERATION_READ_CHOICE, 5, 0, 0, 0, 0};
    hal_can_frame_t c = sealed(0x080u, read, 2);
    assert_int_equal(can_receiver_process(&rx, &c, &pose, &request), CAN_RECEIVER_CONFIG_REQUEST);
    assert_int_equal(request.parameter_id, 5);
    assert_int_equal(request.counter, 2);
    assert_int_equal(request.result, CAN_CONFIG_RESULT_OK);

    /* One of each reject. */
    hal_can_frame_t f = sealed(0x123u, zero, 0);
    assert_int_equal(can_receiver_process(&rx, &f, &pose, &request), CAN_RECEIVER_NOTHING);
    f = sealed(0x100u, zero, 2);
    f.data[7] ^= 0xffu;
    assert_int_equal(can_receiver_process(&rx, &f, &pose, &request), CAN_RECEIVER_NOTHING);
    f = sealed(0x100u, zero, 2);
    f.dlc = 6;
    assert_int_equal(can_receiver_process(&rx, &f, &pose, &request), CAN_RECEIVER_NOTHING);
    assert_int_equal(can_receiver_process(&rx, &c, &pose, &request), CAN_RECEIVER_NOTHING);
    f = sealed(0x101u, zero, 9);
    assert_int_equal(can_receiver_process(&rx, &f, &pose, &request), CAN_RECEIVER_NOTHING);
    const uint8_t out_of_range[6] = {0x00, 0x80, 0, 0, 0, 0}; /* WristX raw -32768 */
    f = sealed(0x100u, out_of_range, 2);
    assert_int_equal(can_receiver_process(&rx, &f, &pose, &request), CAN_RECEIVER_NOTHING);
    /* An orphan: the wrist of 3 waits, the wrist of 4 drops it. */
    f = sealed(0x100u, zero, 3);
    assert_int_equal(can_receiver_process(&rx, &f, &pose, &request), CAN_RECEIVER_NOTHING);
    f = sealed(0x100u, zero, 4);
    assert_int_equal(can_receiver_process(&rx, &f, &pose, &request), CAN_RECEIVER_NOTHING);
    /* The pose times out with the wrist of 4 waiting: a second orphan. */
    can_receiver_pose_timeout(&rx);
    can_receiver_pose_timeout(&rx);

    assert_int_equal(rx.rejects.count[CAN_REJECT_UNKNOWN_ID], 1);
    assert_int_equal(rx.rejects.count[CAN_REJECT_BAD_CRC], 1);
    assert_int_equal(rx.rejects.count[CAN_REJECT_BAD_DLC], 1);
    assert_int_equal(rx.rejects.count[CAN_REJECT_COUNTER_REPEATED], 1);
    assert_int_equal(rx.rejects.count[CAN_REJECT_COUNTER_JUMP], 1);
    assert_int_equal(rx.rejects.count[CAN_REJECT_OUT_OF_RANGE], 1);
    assert_int_equal(rx.rejects.count[CAN_REJECT_ORPHAN_HALF], 2);
    assert_int_equal(can_reject_counters_frames(&rx.rejects), 6);

    /* After the timeout the robot may start again from any counter. */
    hal_can_frame_t w = sealed(0x100u, wrist, 4), o = sealed(0x101u, zero, 4);
    assert_int_equal(can_receiver_process(&rx, &o, &pose, &request), CAN_RECEIVER_NOTHING);
    assert_int_equal(can_receiver_process(&rx, &w, &pose, &request), CAN_RECEIVER_HAND_POSE);
    assert_int_equal(pose.counter, 4);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_filters),
        cmocka_unit_test(test_events_and_counters),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
