/* Posture and status frames from plain structs: scaling, sign of the quaternions, limits,
 * saturation, counter and CRC. Frames are read back with the generated unpackers. */
#include "test_support.h"

#include <math.h>
#include <string.h>

#include "generated/armpose_can.h"
#include "can_frame_guard.h"
#include "can_publish.h"
#include "armpose/sensor_frontend.h"

#define PI_F 3.14159265358979f

static can_posture_t posture_example(void)
{
    can_posture_t p;
    memset(&p, 0, sizeof p);
    /* Both with q0 < 0: sent negated. */
    p.shoulder = (quat_t){-0.8f, 0.0f, -0.6f, 0.0f};
    p.wrist = (quat_t){-0.36f, -0.48f, -0.64f, -0.48f};
    const float theta[7] = {PI_F / 2.0f, -PI_F / 2.0f, PI_F, -PI_F, 0.1f, -0.3f, 1.0f};
    memcpy(p.theta_rad, theta, sizeof theta);
    p.estimator_flags = 0x12345u;
    p.app_state = 3;
    return p;
}

static void assert_sealed(const hal_can_frame_t *frame, uint32_t id, uint8_t counter)
{
    assert_int_equal(frame->id, id);
    assert_int_equal(frame->dlc, 8);
    assert_int_equal(can_frame_counter(frame), counter);
    /* Bits 52..55 are sent as 0. */
    assert_int_equal(frame->data[6] & 0xf0u, 0);
    assert_true(can_frame_crc_ok(frame));
}

/* The limits in can_publish.h are the DBC's. */
static void test_limits_are_the_dbc_ranges(void **state)
{
    (void)state;
    float q = CAN_PUBLISH_QUAT_LIMIT, a = CAN_PUBLISH_ANGLE_LIMIT_DEG;
    float b = CAN_PUBLISH_BIAS_LIMIT_RADPS;
    assert_true(armpose_can_posture_shoulder_quat_shoulder_q1_is_in_phys_range(q));
    assert_true(armpose_can_posture_shoulder_quat_shoulder_q1_is_in_phys_range(-q));
    assert_false(
        armpose_can_posture_shoulder_quat_shoulder_q1_is_in_phys_range(nextafterf(q, INFINITY)));
    assert_true(armpose_can_posture_angles123_theta1_is_in_phys_range(a));
    assert_true(armpose_can_posture_angles123_theta1_is_in_phys_range(-a));
    assert_false(armpose_can_posture_angles123_theta1_is_in_phys_range(nextafterf(a, INFINITY)));
    assert_false(armpose_can_posture_angles123_theta1_is_in_phys_range(nextafterf(-a, -INFINITY)));
    assert_true(armpose_can_status_bias_gyro_bias_x_is_in_phys_range(b));
    assert_false(armpose_can_status_bias_gyro_bias_x_is_in_phys_range(nextafterf(b, INFINITY)));
    /* The front end's word: channel faults in 0..13, flags in 16..23. */
    assert_int_equal(SENSOR_FRONTEND_CHANNEL_FAULTS, 0x3fffu);
    assert_int_equal(SENSOR_FRONTEND_ACCEL_SATURATED, 1u << 16);
    assert_int_equal(SENSOR_FRONTEND_NOT_READY, 1u << 23);
}

static void test_posture_frames(void **state)
{
    (void)state;
    can_posture_t p = posture_example();
    hal_can_frame_t frames[CAN_PUBLISH_POSTURE_FRAMES];
    /* Only the low 4 bits of the counter go out. */
    assert_int_equal(can_publish_posture(&p, 0x1a, frames), 0);
    const uint32_t ids[5] = {0x180u, 0x181u, 0x182u, 0x183u, 0x184u};
    for (int i = 0; i < 5; i++) {
        assert_sealed(&frames[i], ids[i], 0xa);
    }

    struct armpose_can_posture_shoulder_quat_t qs;
    assert_int_equal(armpose_can_posture_shoulder_quat_unpack(&qs, frames[0].data, 8), 0);
    /* 32767 * 0.6 = 19660.2 */
    assert_int_equal(qs.shoulder_q1, 0);
    assert_int_equal(qs.shoulder_q2, 19660);
    assert_int_equal(qs.shoulder_q3, 0);
    struct armpose_can_posture_wrist_quat_t qw;
    assert_int_equal(armpose_can_posture_wrist_quat_unpack(&qw, frames[1].data, 8), 0);
    /* 32767 * (0.48, 0.64, 0.48) = (15728.16, 20970.88, 15728.16) */
    assert_int_equal(qw.wrist_q1, 15728);
    assert_int_equal(qw.wrist_q2, 20971);
    assert_int_equal(qw.wrist_q3, 15728);

    struct armpose_can_posture_angles123_t a123;
    assert_int_equal(armpose_can_posture_angles123_unpack(&a123, frames[2].data, 8), 0);
    assert_int_equal(a123.theta1, 9000);
    assert_int_equal(a123.theta2, -9000);
    /* Float pi is 180.000005 deg: within half an LSB, sent as the limit and not counted. */
    assert_int_equal(a123.theta3, 18000);
    struct armpose_can_posture_angles456_t a456;
    assert_int_equal(armpose_can_posture_angles456_unpack(&a456, frames[3].data, 8), 0);
    assert_int_equal(a456.theta4, -18000);
    assert_int_equal(a456.theta5, 573);   /* 5.7296 deg */
    assert_int_equal(a456.theta6, -1719); /* -17.1887 deg */
    struct armpose_can_posture_angle7_flags_t a7;
    assert_int_equal(armpose_can_posture_angle7_flags_unpack(&a7, frames[4].data, 8), 0);
    assert_int_equal(a7.theta7, 5730); /* 57.2958 deg */
    assert_int_equal(a7.estimator_flags, 0x2345);
    assert_int_equal(a7.app_state, 3);
}

/* Any positive multiple of a quaternion is the same rotation and sends the same frames. */
static void test_posture_normalises_quaternions(void **state)
{
    (void)state;
    can_posture_t p = posture_example();
    hal_can_frame_t unit[CAN_PUBLISH_POSTURE_FRAMES], scaled[CAN_PUBLISH_POSTURE_FRAMES];
    assert_int_equal(can_publish_posture(&p, 1, unit), 0);
    p.shoulder = (quat_t){-1.6f, 0.0f, -1.2f, 0.0f};
    p.wrist = (quat_t){0.036f, 0.048f, 0.064f, 0.048f};
    assert_int_equal(can_publish_posture(&p, 1, scaled), 0);
    for (int i = 0; i < 2; i++) {
        assert_memory_equal(unit[i].data, scaled[i].data, 8);
    }
}

static void test_posture_limits(void **state)
{
    (void)state;
    can_posture_t p = posture_example();
    p.theta_rad[0] = 3.5f; /* 200.5 deg */
    p.theta_rad[1] = -INFINITY;
    p.theta_rad[6] = NAN;
    p.shoulder = (quat_t){0.0f, 0.0f, 0.0f, 0.0f};
    p.wrist = (quat_t){1.0f, NAN, 0.0f, 0.0f};
    p.app_state = 7; /* past the DBC table (0..4): sent as Fault */
    hal_can_frame_t frames[CAN_PUBLISH_POSTURE_FRAMES];
    assert_int_equal(can_publish_posture(&p, 0, frames), 6);
    struct armpose_can_posture_shoulder_quat_t qs;
    assert_int_equal(armpose_can_posture_shoulder_quat_unpack(&qs, frames[0].data, 8), 0);
    assert_int_equal(qs.shoulder_q1 | qs.shoulder_q2 | qs.shoulder_q3, 0);
    struct armpose_can_posture_wrist_quat_t qw;
    assert_int_equal(armpose_can_posture_wrist_quat_unpack(&qw, frames[1].data, 8), 0);
    assert_int_equal(qw.wrist_q1 | qw.wrist_q2 | qw.wrist_q3, 0);
    struct armpose_can_posture_angles123_t a123;
    assert_int_equal(armpose_can_posture_angles123_unpack(&a123, frames[2].data, 8), 0);
    assert_int_equal(a123.theta1, 18000);
    assert_int_equal(a123.theta2, 0);
    struct armpose_can_posture_angle7_flags_t a7;
    assert_int_equal(armpose_can_posture_angle7_flags_unpack(&a7, frames[4].data, 8), 0);
    assert_int_equal(a7.theta7, 0);
    assert_int_equal(a7.app_state, 4); /* a state the DBC lacks goes out as Fault */

    p = posture_example();
    p.app_state = 200;
    p.theta_rad[2] = -3.15f; /* -180.48 deg: more than half an LSB past */
    assert_int_equal(can_publish_posture(&p, 0, frames), 2);
    assert_int_equal(armpose_can_posture_angle7_flags_unpack(&a7, frames[4].data, 8), 0);
    assert_int_equal(a7.app_state, 4);
    assert_int_equal(armpose_can_posture_angles123_unpack(&a123, frames[2].data, 8), 0);
    assert_int_equal(a123.theta3, -18000);
}

static void test_status_frames(void **state)
{
    (void)state;
    can_status_t s;
    memset(&s, 0, sizeof s);
    s.gyro_bias_radps = (vec3_t){0.001f, -0.32767f, 0.4f};
    s.rejected_can_frames = 65535u;
    s.rejected_samples = 65536u;
    s.lost_adc_frames = 300u;
    s.incomplete_poses = 255u;
    s.frontend_status = 0x00a52001u | (1u << 14) | (1u << 31);
    s.pose_stale = true;
    s.config_from_flash = true;
    s.can_bus_off_seen = true;
    hal_can_frame_t frames[CAN_PUBLISH_STATUS_FRAMES];
    assert_int_equal(can_publish_status(&s, 4, frames), 1);
    assert_sealed(&frames[0], 0x190u, 4);
    assert_sealed(&frames[1], 0x191u, 4);
    assert_sealed(&frames[2], 0x192u, 4);

    struct armpose_can_status_bias_t bias;
    assert_int_equal(armpose_can_status_bias_unpack(&bias, frames[0].data, 8), 0);
    assert_int_equal(bias.gyro_bias_x, 100);
    assert_int_equal(bias.gyro_bias_y, -32767);
    assert_int_equal(bias.gyro_bias_z, 32767);
    struct armpose_can_status_counters_t counters;
    assert_int_equal(armpose_can_status_counters_unpack(&counters, frames[1].data, 8), 0);
    assert_int_equal(counters.rejected_can_frames, 65535);
    assert_int_equal(counters.rejected_samples, 65535);
    assert_int_equal(counters.lost_adc_frames, 255);
    assert_int_equal(counters.incomplete_poses, 255);
    struct armpose_can_status_faults_t faults;
    assert_int_equal(armpose_can_status_faults_unpack(&faults, frames[2].data, 8), 0);
    assert_int_equal(faults.channel_faults, 0x2001);
    assert_int_equal(faults.frontend_status, 0xa5);
    assert_int_equal(faults.stale_pose, 1);
    assert_int_equal(faults.pose_fault, 0);
    assert_int_equal(faults.config_source, 1);
    assert_int_equal(faults.can_error_passive, 0);
    assert_int_equal(faults.can_bus_off_seen, 1);
    /* Byte 3 holds the five flags; bits 14, 15 and 29..47 are 0. */
    assert_int_equal(frames[2].data[1] & 0xc0u, 0);
    assert_int_equal(frames[2].data[3], 0x15);
    assert_int_equal(frames[2].data[4] | frames[2].data[5], 0);

    s.gyro_bias_radps = (vec3_t){NAN, -INFINITY, -0.327674f};
    s.pose_fault = true;
    s.can_error_passive = true;
    assert_int_equal(can_publish_status(&s, 0, frames), 2);
    assert_int_equal(armpose_can_status_bias_unpack(&bias, frames[0].data, 8), 0);
    assert_int_equal(bias.gyro_bias_x, 0);
    assert_int_equal(bias.gyro_bias_y, 0);
    assert_int_equal(bias.gyro_bias_z, -32767);
    assert_int_equal(armpose_can_status_faults_unpack(&faults, frames[2].data, 8), 0);
    assert_int_equal(frames[2].data[3], 0x1f);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_limits_are_the_dbc_ranges),
        cmocka_unit_test(test_posture_frames),
        cmocka_unit_test(test_posture_normalises_quaternions),
        cmocka_unit_test(test_posture_limits),
        cmocka_unit_test(test_status_frames),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
