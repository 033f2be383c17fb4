/* Hand pose over CAN: both halves decoded, range-checked and paired by counter.
 *
 * Frames are built with the generated packer and the guard's seal, as the robot would. */
#include "test_support.h"

#include <math.h>
#include <string.h>

#include "generated/armpose_can.h"
#include "can_frame_guard.h"
#include "hand_pose_link.h"

#define FULL (32767.0 * 32767.0)

static hal_can_frame_t wrist_frame(int16_t x, int16_t y, int16_t z, uint8_t counter)
{
    struct armpose_can_hand_pose_wrist_t m;
    armpose_can_hand_pose_wrist_init(&m);
    m.wrist_x = x;
    m.wrist_y = y;
    m.wrist_z = z;
    m.counter = counter;
    hal_can_frame_t frame;
    memset(&frame, 0, sizeof frame);
    frame.id = ARMPOSE_CAN_HAND_POSE_WRIST_FRAME_ID;
    frame.dlc = 8;
    assert_int_equal(armpose_can_hand_pose_wrist_pack(frame.data, &m, 8), 8);
    can_frame_seal(&frame);
    return frame;
}

static hal_can_frame_t orientation_frame(int16_t q1, int16_t q2, int16_t q3, uint8_t counter)
{
    struct armpose_can_hand_pose_orientation_t m;
    armpose_can_hand_pose_orientation_init(&m);
    m.hand_q1 = q1;
    m.hand_q2 = q2;
    m.hand_q3 = q3;
    m.counter = counter;
    hal_can_frame_t frame;
    memset(&frame, 0, sizeof frame);
    frame.id = ARMPOSE_CAN_HAND_POSE_ORIENTATION_FRAME_ID;
    frame.dlc = 8;
    assert_int_equal(armpose_can_hand_pose_orientation_pack(frame.data, &m, 8), 8);
    can_frame_seal(&frame);
    return frame;
}

/* The rebuilt quaternion, in double, as the protocol defines it. */
static quat_t expected_hand(int32_t r1, int32_t r2, int32_t r3)
{
    double sum = (double)r1 * r1 + (double)r2 * r2 + (double)r3 * r3;
    double w = sum <= FULL ? sqrt(FULL - sum) : 0.0;
    double n = sum <= FULL ? 32767.0 : sqrt(sum);
    return (quat_t){(float)(w / n), (float)(r1 / n), (float)(r2 / n), (float)(r3 / n)};
}

static hand_pose_link_result_t receive(hand_pose_link_t *link, hal_can_frame_t frame,
                                       hand_pose_t *pose)
{
    return hand_pose_link_receive(link, &frame, pose);
}

static void assert_result(hand_pose_link_result_t result, can_reject_t reject, bool orphan,
                          bool ready)
{
    assert_int_equal(result.reject, reject);
    assert_int_equal(result.orphan_dropped, orphan);
    assert_int_equal(result.pose_ready, ready);
}

/* The link's constants are the DBC's. */
static void test_constants_match_the_dbc(void **state)
{
    (void)state;
    assert_int_equal(HAND_POSE_LINK_WRIST_ID, ARMPOSE_CAN_HAND_POSE_WRIST_FRAME_ID);
    assert_int_equal(HAND_POSE_LINK_ORIENTATION_ID, ARMPOSE_CAN_HAND_POSE_ORIENTATION_FRAME_ID);
    assert_near(armpose_can_hand_pose_orientation_hand_q1_decode(HAND_POSE_LINK_QUAT_FULL_SCALE),
                1.0f, 1e-7f);
    assert_true(armpose_can_hand_pose_orientation_hand_q1_is_in_range(-32767));
    assert_false(armpose_can_hand_pose_orientation_hand_q1_is_in_range(-32768));
    /* ceil(32767 sqrt(3) + 3/4) */
    assert_int_equal(HAND_POSE_LINK_QUAT_TOLERANCE, (uint32_t)ceil(32767.0 * sqrt(3.0) + 0.75));
    assert_true(hand_pose_link_handles(0x100u));
    assert_true(hand_pose_link_handles(0x101u));
    assert_false(hand_pose_link_handles(0x080u));
    assert_false(hand_pose_link_handles(0x102u));
}

static void test_wrist_then_orientation(void **state)
{
    (void)state;
    hand_pose_link_t link;
    hand_pose_link_init(&link);
    hand_pose_t pose;
    memset(&pose, 0, sizeof pose);
    assert_result(receive(&link, wrist_frame(20000, -10000, 123, 4), &pose), CAN_REJECT_NONE, false,
                  false);
    /* 90 degrees about z: round(32767 sqrt(1/2)) = 23170. */
    assert_result(receive(&link, orientation_frame(0, 0, 23170, 4), &pose), CAN_REJECT_NONE, false,
                  true);
    assert_int_equal(pose.counter, 4);
    assert_vec3_near(pose.wrist_m, ((vec3_t){1.0f, -0.5f, 0.00615f}), 2e-7f);
    assert_quat_near(pose.hand, expected_hand(0, 0, 23170), 2e-7f);
    assert_near(quat_norm(pose.hand), 1.0f, 2e-7f);
    assert_near(pose.hand.w, 0.70710678f, 2e-5f); /* within the rounding of 23170 */
    assert_int_equal(link.pending, HAND_POSE_HALF_NONE);
}

static void test_orientation_then_wrist(void **state)
{
    (void)state;
    hand_pose_link_t link;
    hand_pose_link_init(&link);
    hand_pose_t pose;
    memset(&pose, 0, sizeof pose);
    assert_result(receive(&link, orientation_frame(-1000, 2000, -3000, 15), &pose), CAN_REJECT_NONE,
                  false, false);
    assert_result(receive(&link, wrist_frame(-32767, 32767, 0, 15), &pose), CAN_REJECT_NONE, false,
                  true);
    assert_int_equal(pose.counter, 15);
    /* The range edges: +-32767 LSB of 0.05 mm. */
    assert_vec3_near(pose.wrist_m, ((vec3_t){-1.63835f, 1.63835f, 0.0f}), 2e-7f);
    assert_quat_near(pose.hand, expected_hand(-1000, 2000, -3000), 2e-7f);
    /* The next sample, in the other order. */
    assert_result(receive(&link, wrist_frame(1, 2, 3, 0), &pose), CAN_REJECT_NONE, false, false);
    assert_result(receive(&link, orientation_frame(0, 0, 0, 0), &pose), CAN_REJECT_NONE, false,
                  true);
    assert_int_equal(pose.counter, 0);
    assert_quat_near(pose.hand, QUAT_IDENTITY, 0.0f);
}

static void test_orphan_halves(void **state)
{
    (void)state;
    hand_pose_link_t link;
    hand_pose_link_init(&link);
    hand_pose_t pose;
    memset(&pose, 0, sizeof pose);
    /* The orientation of 1 was lost: the wrist of 1 goes when the wrist of 2 arrives. */
    assert_result(receive(&link, wrist_frame(100, 0, 0, 1), &pose), CAN_REJECT_NONE, false, false);
    assert_result(receive(&link, wrist_frame(200, 0, 0, 2), &pose), CAN_REJECT_NONE, true, false);
    assert_result(receive(&link, orientation_frame(0, 0, 0, 2), &pose), CAN_REJECT_NONE, false,
                  true);
    assert_int_equal(pose.counter, 2);
    assert_near(pose.wrist_m.x, 200.0f * 5e-5f, 1e-9f);

    /* The wrist of 3 was lost: its orientation goes when the orientation of 4 arrives. */
    assert_result(receive(&link, orientation_frame(0, 0, 1, 3), &pose), CAN_REJECT_NONE, false,
                  false);
    assert_result(receive(&link, orientation_frame(0, 0, 2, 4), &pose), CAN_REJECT_NONE, true,
                  false);
    assert_result(receive(&link, wrist_frame(400, 0, 0, 4), &pose), CAN_REJECT_NONE, false, true);
    assert_quat_near(pose.hand, expected_hand(0, 0, 2), 1e-7f);

    /* Halves of different samples do not pair: the wrist of 5 goes when the orientation of
     * 6 arrives, which then waits for its own wrist. */
    assert_result(receive(&link, wrist_frame(500, 0, 0, 5), &pose), CAN_REJECT_NONE, false, false);
    assert_result(receive(&link, orientation_frame(0, 0, 6, 6), &pose), CAN_REJECT_NONE, true,
                  false);
    assert_result(receive(&link, wrist_frame(600, 0, 0, 6), &pose), CAN_REJECT_NONE, false, true);
    assert_near(pose.wrist_m.x, 600.0f * 5e-5f, 1e-9f);
    assert_int_equal(pose.counter, 6);
}

static void test_corrupted_frames_do_not_pair(void **state)
{
    (void)state;
    hand_pose_link_t link;
    hand_pose_link_init(&link);
    hand_pose_t pose;
    memset(&pose, 0, sizeof pose);
    hal_can_frame_t bad = wrist_frame(100, 200, 300, 1);
    bad.data[1] ^= 0x04u;
    assert_result(receive(&link, bad, &pose), CAN_REJECT_BAD_CRC, false, false);
    assert_int_equal(link.pending, HAND_POSE_HALF_NONE);

    assert_result(receive(&link, orientation_frame(0, 0, 0, 1), &pose), CAN_REJECT_NONE, false,
                  false);
    bad = wrist_frame(100, 200, 300, 1);
    bad.dlc = 7;
    assert_result(receive(&link, bad, &pose), CAN_REJECT_BAD_DLC, false, false);
    bad = wrist_frame(100, 200, 300, 1);
    bad.data[7] = (uint8_t)~bad.data[7];
    assert_result(receive(&link, bad, &pose), CAN_REJECT_BAD_CRC, false, false);
    /* A rejected frame left no counter history: the good copy is the first of its stream. */
    assert_result(receive(&link, wrist_frame(100, 200, 300, 1), &pose), CAN_REJECT_NONE, false,
                  true);
    assert_vec3_near(pose.wrist_m, ((vec3_t){0.005f, 0.01f, 0.015f}), 1e-9f);

    hal_can_frame_t other = wrist_frame(0, 0, 0, 2);
    other.id = 0x102u;
    assert_result(receive(&link, other, &pose), CAN_REJECT_UNKNOWN_ID, false, false);
}

static void test_repeated_and_jumping_counters(void **state)
{
    (void)state;
    hand_pose_link_t link;
    hand_pose_link_init(&link);
    hand_pose_t pose;
    memset(&pose, 0, sizeof pose);
    assert_result(receive(&link, wrist_frame(1, 1, 1, 7), &pose), CAN_REJECT_NONE, false, false);
    assert_result(receive(&link, orientation_frame(0, 0, 0, 7), &pose), CAN_REJECT_NONE, false,
                  true);
    /* A stuck robot repeating its last frames makes no new pose. */
    assert_result(receive(&link, wrist_frame(1, 1, 1, 7), &pose), CAN_REJECT_COUNTER_REPEATED,
                  false, false);
    assert_result(receive(&link, orientation_frame(0, 0, 0, 7), &pose), CAN_REJECT_COUNTER_REPEATED,
                  false, false);
    assert_int_equal(link.pending, HAND_POSE_HALF_NONE);
    /* Seven steps on (six samples lost) still pairs. */
    assert_result(receive(&link, wrist_frame(2, 2, 2, 14), &pose), CAN_REJECT_NONE, false, false);
    assert_result(receive(&link, orientation_frame(0, 0, 0, 14), &pose), CAN_REJECT_NONE, false,
                  true);
    /* Eight steps: both halves rejected, and both streams resynchronised by them. */
    assert_result(receive(&link, wrist_frame(3, 3, 3, 6), &pose), CAN_REJECT_COUNTER_JUMP, false,
                  false);
    assert_result(receive(&link, orientation_frame(0, 0, 0, 6), &pose), CAN_REJECT_COUNTER_JUMP,
                  false, false);
    assert_result(receive(&link, orientation_frame(0, 0, 0, 7), &pose), CAN_REJECT_NONE, false,
                  false);
    assert_result(receive(&link, wrist_frame(4, 4, 4, 7), &pose), CAN_REJECT_NONE, false, true);
    assert_int_equal(pose.counter, 7);
}

static void test_wrist_range(void **state)
{
    (void)state;
    vec3_t wrist = {9.0f, 9.0f, 9.0f};
    uint8_t counter = 99;
    hal_can_frame_t frame = wrist_frame(-32768, 0, 0, 3);
    assert_int_equal(hand_pose_decode_wrist(frame.data, &wrist, &counter), CAN_REJECT_OUT_OF_RANGE);
    frame = wrist_frame(0, -32768, 0, 3);
    assert_int_equal(hand_pose_decode_wrist(frame.data, &wrist, &counter), CAN_REJECT_OUT_OF_RANGE);
    frame = wrist_frame(0, 0, -32768, 3);
    assert_int_equal(hand_pose_decode_wrist(frame.data, &wrist, &counter), CAN_REJECT_OUT_OF_RANGE);
    assert_int_equal(counter, 99);
    frame = wrist_frame(-32767, 32767, -1, 3);
    assert_int_equal(hand_pose_decode_wrist(frame.data, &wrist, &counter), CAN_REJECT_NONE);
    assert_vec3_near(wrist, ((vec3_t){-1.63835f, 1.63835f, -5e-5f}), 2e-7f);
    assert_int_equal(counter, 3);
}

static void test_orientation_range(void **state)
{
    (void)state;
    quat_t q = QUAT_IDENTITY;
    uint8_t counter = 0;
    hal_can_frame_t frame = orientation_frame(-32768, 0, 0, 1);
    assert_int_equal(hand_pose_decode_orientation(frame.data, &q, &counter),
                     CAN_REJECT_OUT_OF_RANGE);
    frame = orientation_frame(0, 0, -32768, 1);
    assert_int_equal(hand_pose_decode_orientation(frame.data, &q, &counter),
                     CAN_REJECT_OUT_OF_RANGE);

    /* |q_v| = 1 exactly: a half turn, q0 = 0. */
    frame = orientation_frame(-32767, 0, 0, 1);
    assert_int_equal(hand_pose_decode_orientation(frame.data, &q, &counter), CAN_REJECT_NONE);
    assert_quat_near(q, ((quat_t){0.0f, -1.0f, 0.0f, 0.0f}), 0.0f);

    /* The tolerance edge: sum - 32767^2 = 56755 is rounding, 56756 is not a rotation. */
    frame = orientation_frame(32764, 248, 438, 1);
    assert_int_equal(hand_pose_decode_orientation(frame.data, &q, &counter), CAN_REJECT_NONE);
    assert_quat_near(q, expected_hand(32764, 248, 438), 1e-7f);
    assert_near(q.w, 0.0f, 0.0f);
    assert_near(quat_norm(q), 1.0f, 2e-7f);
    frame = orientation_frame(32764, 145, 482, 1);
    assert_int_equal(hand_pose_decode_orientation(frame.data, &q, &counter),
                     CAN_REJECT_OUT_OF_RANGE);
    /* All three components at full scale: |q_v|^2 = 3. */
    frame = orientation_frame(32767, -32767, 32767, 1);
    assert_int_equal(hand_pose_decode_orientation(frame.data, &q, &counter),
                     CAN_REJECT_OUT_OF_RANGE);

    /* The rounded components of a real unit quaternion all pass and rebuild it. */
    test_rng_t rng = test_rng_seeded(11);
    for (int i = 0; i < 2000; i++) {
        quat_t truth = test_random_quat(&rng);
        if (truth.w < 0.0f) {
            truth = (quat_t){-truth.w, -truth.x, -truth.y, -truth.z};
        }
        int16_t r[3] = {(int16_t)lround(32767.0 * (double)truth.x),
                        (int16_t)lround(32767.0 * (double)truth.y),
                        (int16_t)lround(32767.0 * (double)truth.z)};
        frame = orientation_frame(r[0], r[1], r[2], 1);
        assert_int_equal(hand_pose_decode_orientation(frame.data, &q, &counter), CAN_REJECT_NONE);
        assert_quat_near(q, expected_hand(r[0], r[1], r[2]), 2e-7f);
        assert_same_rotation(q, truth, 5e-3f);
    }
}

static void test_out_of_range_half_leaves_the_waiting_one(void **state)
{
    (void)state;
    hand_pose_link_t link;
    hand_pose_link_init(&link);
    hand_pose_t pose;
    memset(&pose, 0, sizeof pose);
    assert_result(receive(&link, wrist_frame(1, 2, 3, 9), &pose), CAN_REJECT_NONE, false, false);
    assert_result(receive(&link, orientation_frame(32767, 32767, 0, 9), &pose),
                  CAN_REJECT_OUT_OF_RANGE, false, false);
    assert_int_equal(link.pending, HAND_POSE_HALF_WRIST);
    /* ... until the next sample's half drops it. */
    assert_result(receive(&link, wrist_frame(1, 2, 3, 10), &pose), CAN_REJECT_NONE, true, false);
}

static void test_reset(void **state)
{
    (void)state;
    hand_pose_link_t link;
    hand_pose_link_init(&link);
    hand_pose_t pose;
    memset(&pose, 0, sizeof pose);
    assert_false(hand_pose_link_reset(&link));
    assert_result(receive(&link, wrist_frame(1, 2, 3, 5), &pose), CAN_REJECT_NONE, false, false);
    assert_true(hand_pose_link_reset(&link));
    /* The waiting wrist is gone; and a restarted robot may begin with any counter, even
     * the last one seen. */
    assert_result(receive(&link, orientation_frame(0, 0, 0, 5), &pose), CAN_REJECT_NONE, false,
                  false);
    assert_result(receive(&link, wrist_frame(1, 2, 3, 5), &pose), CAN_REJECT_NONE, false, true);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_constants_match_the_dbc),
        cmocka_unit_test(test_wrist_then_orientation),
        cmocka_unit_test(test_orientation_then_wrist),
        cmocka_unit_test(test_orphan_halves),
        cmocka_unit_test(test_corrupted_frames_do_not_pair),
        cmocka_unit_test(test_repeated_and_jumping_counters),
        cmocka_unit_test(test_wrist_range),
        cmocka_unit_test(test_orientation_range),
        cmocka_unit_test(test_out_of_range_half_leaves_the_waiting_one),
        cmocka_unit_test(test_reset),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
