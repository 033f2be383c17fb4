/* The supervision both pipelines share (armpose/supervision.h): each decision from the
 * judgements it is given, exactly, flag word by flag word. */
#include "test_support.h"

#include "armpose/supervision.h"

static const bool ALL_BELOW[3] = {true, true, true};

static void test_a_rejected_sample_keeps_the_state_it_found(void **state)
{
    (void)state;
    supervision_t s;
    supervision_reset(&s);
    /* Before the first fit: initialising, whatever came before. */
    s.last_flags = ESTIMATOR_FLAG_TRACKING;
    assert_int_equal(supervision_rejected(&s, false),
                     ESTIMATOR_FLAG_INITIALISING | ESTIMATOR_FLAG_INPUT_REJECTED);
    /* Started: the state bit and a mismatch persist, what was true of one sample does not. */
    s.last_flags = ESTIMATOR_FLAG_TRACKING | ESTIMATOR_FLAG_MODEL_MISMATCH |
                   ESTIMATOR_FLAG_GYRO_ONLY | ESTIMATOR_FLAG_GIMBAL_THETA2 |
                   ESTIMATOR_FLAG_ACCEL_SATURATED | ESTIMATOR_FLAG_RESTARTED;
    assert_int_equal(supervision_rejected(&s, true), ESTIMATOR_FLAG_TRACKING |
                                                         ESTIMATOR_FLAG_MODEL_MISMATCH |
                                                         ESTIMATOR_FLAG_INPUT_REJECTED);
}

static void test_front_end_saturation_carries_and_nothing_else(void **state)
{
    (void)state;
    const uint32_t input = ESTIMATOR_FLAG_ACCEL_SATURATED | ESTIMATOR_FLAG_GYRO_SATURATED |
                           ESTIMATOR_INPUT_GYRO_X_UNUSABLE | ESTIMATOR_INPUT_POSE_STALE |
                           ESTIMATOR_FLAG_TRACKING;
    assert_int_equal(supervision_front_end_flags(input),
                     ESTIMATOR_FLAG_ACCEL_SATURATED | ESTIMATOR_FLAG_GYRO_SATURATED);
}

static void test_a_gyro_axis_stays_out_one_sample_after_it_returns(void **state)
{
    (void)state;
    supervision_t s;
    supervision_reset(&s);
    bool usable[3];
    assert_int_equal(supervision_gyro_axes(&s, 0, ALL_BELOW, usable), 0);
    assert_true(usable[0] && usable[1] && usable[2]);
    const bool y_beyond[3] = {true, false, true};
    assert_int_equal(supervision_gyro_axes(&s, 0, y_beyond, usable), ESTIMATOR_FLAG_GYRO_SATURATED);
    assert_true(usable[0] && !usable[1] && usable[2]);
    /* Back in range: not saturated, but the filter inversion still differences against the
     * saturated reading. */
    assert_int_equal(supervision_gyro_axes(&s, 0, ALL_BELOW, usable), 0);
    assert_true(usable[0] && !usable[1] && usable[2]);
    assert_int_equal(supervision_gyro_axes(&s, 0, ALL_BELOW, usable), 0);
    assert_true(usable[0] && usable[1] && usable[2]);
}

static void test_an_axis_marked_unusable_is_out_of_range_whatever_it_reads(void **state)
{
    (void)state;
    const uint32_t marks[3] = {ESTIMATOR_INPUT_GYRO_X_UNUSABLE, ESTIMATOR_INPUT_GYRO_Y_UNUSABLE,
                               ESTIMATOR_INPUT_GYRO_Z_UNUSABLE};
    for (int axis = 0; axis < 3; axis++) {
        supervision_t s;
        supervision_reset(&s);
        bool usable[3];
        assert_int_equal(supervision_gyro_axes(&s, marks[axis], ALL_BELOW, usable),
                         ESTIMATOR_FLAG_GYRO_SATURATED);
        for (int i = 0; i < 3; i++) {
            assert_int_equal(usable[i], i != axis);
        }
    }
}

static void test_the_gate(void **state)
{
    (void)state;
    assert_true(supervision_gate_condition(ESTIMATOR_FLAG_ACCEL_SATURATED, false));
    assert_true(supervision_gate_condition(0, true));
    assert_false(supervision_gate_condition(ESTIMATOR_FLAG_GYRO_SATURATED, false));
    uint32_t flags = 0;
    assert_true(supervision_gated(true, true, false, 0, &flags));
    assert_true(supervision_gated(true, false, true, 0, &flags));
    assert_false(supervision_gated(true, false, false, 0, &flags));
    /* Disabled, the gate holds nothing back. */
    assert_false(supervision_gated(false, true, true, 0, &flags));
    assert_int_equal(flags, 0);
    /* A stale pose is gyro-only even with the gate disabled, and says so. */
    assert_true(supervision_gated(false, false, false, ESTIMATOR_INPUT_POSE_STALE, &flags));
    assert_int_equal(flags, ESTIMATOR_FLAG_POSE_STALE);
}

static void test_restart_and_waiting_words(void **state)
{
    (void)state;
    assert_int_equal(
        supervision_restarted(ESTIMATOR_FLAG_GYRO_ONLY | ESTIMATOR_FLAG_ACCEL_SATURATED),
        ESTIMATOR_FLAG_RESTARTED | ESTIMATOR_FLAG_ACCEL_SATURATED);
    assert_int_equal(supervision_waiting(ESTIMATOR_FLAG_POSE_STALE),
                     ESTIMATOR_FLAG_POSE_STALE | ESTIMATOR_FLAG_INITIALISING |
                         ESTIMATOR_FLAG_GYRO_ONLY);
}

static void test_an_accepted_sample_sets_one_state_bit_and_is_remembered(void **state)
{
    (void)state;
    supervision_t s;
    supervision_reset(&s);
    assert_int_equal(supervision_accepted(&s, 0, false, false, false, false),
                     ESTIMATOR_FLAG_INITIALISING);
    assert_int_equal(s.last_flags, ESTIMATOR_FLAG_INITIALISING);
    uint32_t flags = supervision_accepted(&s, ESTIMATOR_FLAG_GYRO_ONLY, true, true, true, true);
    assert_int_equal(flags, ESTIMATOR_FLAG_GYRO_ONLY | ESTIMATOR_FLAG_TRACKING |
                                ESTIMATOR_FLAG_MODEL_MISMATCH | ESTIMATOR_FLAG_GIMBAL_THETA2 |
                                ESTIMATOR_FLAG_GIMBAL_THETA6);
    assert_int_equal(s.last_flags, flags);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_a_rejected_sample_keeps_the_state_it_found),
        cmocka_unit_test(test_front_end_saturation_carries_and_nothing_else),
        cmocka_unit_test(test_a_gyro_axis_stays_out_one_sample_after_it_returns),
        cmocka_unit_test(test_an_axis_marked_unusable_is_out_of_range_whatever_it_reads),
        cmocka_unit_test(test_the_gate),
        cmocka_unit_test(test_restart_and_waiting_words),
        cmocka_unit_test(test_an_accepted_sample_sets_one_state_bit_and_is_remembered),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
