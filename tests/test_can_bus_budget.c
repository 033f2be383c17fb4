/* The bus budget constants: the frame length formula and the posture rate bound (the
 * figures themselves are held to scripts/armpose/busload.py by tests/python/
 * test_busload.py). */
#include "test_support.h"

#include "generated/armpose_can.h"
#include "can_bus_budget.h"

static void test_frame_bits(void **state)
{
    (void)state;
    /* 8n + 44 + floor((34 + 8n - 1) / 4) + 3 at n = 8: 64 + 44 + 24 + 3. */
    unsigned n = 8;
    assert_int_equal(CAN_BUS_FRAME_BITS_WORST, 8u * n + 44u + (34u + 8u * n - 1u) / 4u + 3u);
    assert_int_equal(CAN_BUS_FRAME_BITS_WORST, 135);
    assert_int_equal(CAN_BUS_BUDGET_BITS_PER_S, 500000);
}

static void test_rates_follow_the_dbc(void **state)
{
    (void)state;
    assert_int_equal(1000u / ARMPOSE_CAN_POSTURE_SHOULDER_QUAT_CYCLE_TIME_MS,
                     CAN_BUS_DEFAULT_POSTURE_RATE_HZ);
    assert_int_equal(1000u / ARMPOSE_CAN_STATUS_BIAS_CYCLE_TIME_MS, CAN_BUS_DEFAULT_STATUS_RATE_HZ);
    /* The hand pose, the configuration pair at 100 Hz, the calibration pair at 10 Hz. */
    assert_int_equal(1000u / ARMPOSE_CAN_HAND_POSE_WRIST_CYCLE_TIME_MS +
                         1000u / ARMPOSE_CAN_HAND_POSE_ORIENTATION_CYCLE_TIME_MS + 2u * 100u +
                         2u * 10u,
                     CAN_BUS_FIXED_FRAMES_PER_S);
}

static void test_max_posture_rate_is_the_largest_within_budget(void **state)
{
    (void)state;
    unsigned status = CAN_BUS_DEFAULT_STATUS_RATE_HZ;
    assert_true(CAN_BUS_LOAD_BITS_PER_S(CAN_BUS_DEFAULT_POSTURE_RATE_HZ, status) <=
                CAN_BUS_BUDGET_BITS_PER_S);
    assert_true(CAN_BUS_LOAD_BITS_PER_S(CAN_MAX_POSTURE_RATE_HZ, status) <=
                CAN_BUS_BUDGET_BITS_PER_S);
    assert_true(CAN_BUS_LOAD_BITS_PER_S(CAN_MAX_POSTURE_RATE_HZ + 1u, status) >
                CAN_BUS_BUDGET_BITS_PER_S);
    /* The defaults: 2750 frames/s (the calibration's two messages included), 37.1 % of
     * 1 Mbit/s. */
    assert_int_equal(CAN_BUS_LOAD_BITS_PER_S(100u, 10u), 371250u);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_frame_bits),
        cmocka_unit_test(test_rates_follow_the_dbc),
        cmocka_unit_test(test_max_posture_rate_is_the_largest_within_budget),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
