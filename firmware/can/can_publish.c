#include "can_publish.h"

#include <math.h>
#include <string.h>

#include "generated/armpose_can.h"
#include "can_frame_guard.h"
#include "armpose/sensor_frontend.h"

#define RAD_TO_DEG 57.29577951308232f
#define FRONTEND_FLAGS_SHIFT 16u
#define FRONTEND_FLAGS_MASK 0xffu

/* Limit a physical value to +-limit before the generated encoder sees it: its float to
 * integer conversion is undefined beyond the integer's range. lsb is the signal's scale. */
static float limited_value(float value, float limit, float lsb, uint32_t *changed)
{
    if (!isfinite(value)) {
        ++*changed;
        return 0.0f;
    }
    float slack = 0.5f * lsb;
    if (value > limit) {
        *changed += value > limit + slack ? 1u : 0u;
        return limit;
    }
    if (value < -limit) {
        *changed += value < -limit - slack ? 1u : 0u;
        return -limit;
    }
    return value;
}

static uint16_t saturate_u16(uint32_t value)
{
    return value > UINT16_MAX ? (uint16_t)UINT16_MAX : (uint16_t)value;
}

static uint8_t saturate_u8(uint32_t value)
{
    return value > UINT8_MAX ? (uint8_t)UINT8_MAX : (uint8_t)value;
}

/* The receiver rebuilds q0 = sqrt(1 - |q_v|^2) >= 0, which is right only for a unit
 * quaternion with q0 >= 0; q and -q are the same rotation. */
static vec3_t sendable_vector_part(quat_t q, uint32_t *changed)
{
    float norm = sqrtf(q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z);
    if (!isfinite(norm) || !(norm > 0.0f)) {
        ++*changed;
        return (vec3_t){0.0f, 0.0f, 0.0f};
    }
    float s = (q.w < 0.0f ? -1.0f : 1.0f) / norm;
    return (vec3_t){q.x * s, q.y * s, q.z * s};
}

static void start_frame(hal_can_frame_t *frame, uint32_t id)
{
    memset(frame, 0, sizeof *frame);
    frame->id = id;
    frame->dlc = CAN_FRAME_DLC;
}

uint32_t can_publish_posture(const can_posture_t *posture, uint8_t counter,
                             hal_can_frame_t frames[CAN_PUBLISH_POSTURE_FRAMES])
{
    uint32_t changed = 0;
    const float q_lsb = armpose_can_posture_shoulder_quat_shoulder_q1_decode(1);
    const float angle_lsb = armpose_can_posture_angles123_theta1_decode(1);
    counter = (uint8_t)(counter & CAN_FRAME_COUNTER_MASK);
    float deg[7];
    for (int i = 0; i < 7; i++) {
        deg[i] = limited_value(posture->theta_rad[i] * RAD_TO_DEG, CAN_PUBLISH_ANGLE_LIMIT_DEG,
                               angle_lsb, &changed);
    }

    vec3_t qs = sendable_vector_part(posture->shoulder, &changed);
    struct armpose_can_posture_shoulder_quat_t shoulder;
    armpose_can_posture_shoulder_quat_init(&shoulder);
    shoulder.shoulder_q1 = armpose_can_posture_shoulder_quat_shoulder_q1_encode(
        limited_value(qs.x, CAN_PUBLISH_QUAT_LIMIT, q_lsb, &changed));
    shoulder.shoulder_q2 = armpose_can_posture_shoulder_quat_shoulder_q2_encode(
        limited_value(qs.y, CAN_PUBLISH_QUAT_LIMIT, q_lsb, &changed));
    shoulder.shoulder_q3 = armpose_can_posture_shoulder_quat_shoulder_q3_encode(
        limited_value(qs.z, CAN_PUBLISH_QUAT_LIMIT, q_lsb, &changed));
    shoulder.counter = counter;
    start_frame(&frames[0], ARMPOSE_CAN_POSTURE_SHOULDER_QUAT_FRAME_ID);
    (void)armpose_can_posture_shoulder_quat_pack(frames[0].data, &shoulder, CAN_FRAME_DLC);

    vec3_t qw = sendable_vector_part(posture->wrist, &changed);
    struct armpose_can_posture_wrist_quat_t wrist;
    armpose_can_posture_wrist_quat_init(&wrist);
    wrist.wrist_q1 = armpose_can_posture_wrist_quat_wrist_q1_encode(
        limited_value(qw.x, CAN_PUBLISH_QUAT_LIMIT, q_lsb, &changed));
    wrist.wrist_q2 = armpose_can_posture_wrist_quat_wrist_q2_encode(
        limited_value(qw.y, CAN_PUBLISH_QUAT_LIMIT, q_lsb, &changed));
    wrist.wrist_q3 = armpose_can_posture_wrist_quat_wrist_q3_encode(
        limited_value(qw.z, CAN_PUBLISH_QUAT_LIMIT, q_lsb, &changed));
    wrist.counter = counter;
    start_frame(&frames[1], ARMPOSE_CAN_POSTURE_WRIST_QUAT_FRAME_ID);
    (void)armpose_can_posture_wrist_quat_pack(frames[1].data, &wrist, CAN_FRAME_DLC);

    struct armpose_can_posture_angles123_t a123;
    armpose_can_posture_angles123_init(&a123);
    a123.theta1 = armpose_can_posture_angles123_theta1_encode(deg[0]);
    a123.theta2 = armpose_can_posture_angles123_theta2_encode(deg[1]);
    a123.theta3 = armpose_can_posture_angles123_theta3_encode(deg[2]);
    a123.counter = counter;
    start_frame(&frames[2], ARMPOSE_CAN_POSTURE_ANGLES123_FRAME_ID);
    (void)armpose_can_posture_angles123_pack(frames[2].data, &a123, CAN_FRAME_DLC);

    struct armpose_can_posture_angles456_t a456;
    armpose_can_posture_angles456_init(&a456);
    a456.theta4 = armpose_can_posture_angles456_theta4_encode(deg[3]);
    a456.theta5 = armpose_can_posture_angles456_theta5_encode(deg[4]);
    a456.theta6 = armpose_can_posture_angles456_theta6_encode(deg[5]);
    a456.counter = counter;
    start_frame(&frames[3], ARMPOSE_CAN_POSTURE_ANGLES456_FRAME_ID);
    (void)armpose_can_posture_angles456_pack(frames[3].data, &a456, CAN_FRAME_DLC);

    struct armpose_can_posture_angle7_flags_t a7;
    armpose_can_posture_angle7_flags_init(&a7);
    a7.theta7 = armpose_can_posture_angle7_flags_theta7_encode(deg[6]);
    a7.estimator_flags = (uint16_t)(posture->estimator_flags & 0xffffu);
    /* A state beyond the DBC's table goes out as its last value, Fault: a receiver must
     * never read an unknown state as a good one. */
    bool state_known = armpose_can_posture_angle7_flags_app_state_is_in_range(posture->app_state);
    a7.app_state = state_known ? posture->app_state : CAN_PUBLISH_APP_STATE_LIMIT;
    changed += state_known ? 0u : 1u;
    a7.counter = counter;
    start_frame(&frames[4], ARMPOSE_CAN_POSTURE_ANGLE7_FLAGS_FRAME_ID);
    (void)armpose_can_posture_angle7_flags_pack(frames[4].data, &a7, CAN_FRAME_DLC);

    for (uint32_t i = 0; i < CAN_PUBLISH_POSTURE_FRAMES; i++) {
        can_frame_seal(&frames[i]);
    }
    return changed;
}

uint32_t can_publish_status(const can_status_t *status, uint8_t counter,
                            hal_can_frame_t frames[CAN_PUBLISH_STATUS_FRAMES])
{
    uint32_t changed = 0;
    const float bias_lsb = armpose_can_status_bias_gyro_bias_x_decode(1);
    counter = (uint8_t)(counter & CAN_FRAME_COUNTER_MASK);

    struct armpose_can_status_bias_t bias;
    armpose_can_status_bias_init(&bias);
    bias.gyro_bias_x = armpose_can_status_bias_gyro_bias_x_encode(
        limited_value(status->gyro_bias_radps.x, CAN_PUBLISH_BIAS_LIMIT_RADPS, bias_lsb, &changed));
    bias.gyro_bias_y = armpose_can_status_bias_gyro_bias_y_encode(
        limited_value(status->gyro_bias_radps.y, CAN_PUBLISH_BIAS_LIMIT_RADPS, bias_lsb, &changed));
    bias.gyro_bias_z = armpose_can_status_bias_gyro_bias_z_encode(
        limited_value(status->gyro_bias_radps.z, CAN_PUBLISH_BIAS_LIMIT_RADPS, bias_lsb, &changed));
    bias.counter = counter;
    start_frame(&frames[0], ARMPOSE_CAN_STATUS_BIAS_FRAME_ID);
    (void)armpose_can_status_bias_pack(frames[0].data, &bias, CAN_FRAME_DLC);

    struct armpose_can_status_counters_t counters;
    armpose_can_status_counters_init(&counters);
    counters.rejected_can_frames = saturate_u16(status->rejected_can_frames);
    counters.rejected_samples = saturate_u16(status->rejected_samples);
    counters.lost_adc_frames = saturate_u8(status->lost_adc_frames);
    counters.incomplete_poses = saturate_u8(status->incomplete_poses);
    counters.counter = counter;
    start_frame(&frames[1], ARMPOSE_CAN_STATUS_COUNTERS_FRAME_ID);
    (void)armpose_can_status_counters_pack(frames[1].data, &counters, CAN_FRAME_DLC);

    struct armpose_can_status_faults_t faults;
    armpose_can_status_faults_init(&faults);
    faults.channel_faults = (uint16_t)(status->frontend_status & SENSOR_FRONTEND_CHANNEL_FAULTS);
    faults.frontend_status =
        (uint8_t)((status->frontend_status >> FRONTEND_FLAGS_SHIFT) & FRONTEND_FLAGS_MASK);
    faults.stale_pose = status->pose_stale ? 1u : 0u;
    faults.pose_fault = status->pose_fault ? 1u : 0u;
    faults.config_source = status->config_from_flash ? 1u : 0u;
    faults.can_error_passive = status->can_error_passive ? 1u : 0u;
    faults.can_bus_off_seen = status->can_bus_off_seen ? 1u : 0u;
    faults.counter = counter;
    start_frame(&frames[2], ARMPOSE_CAN_STATUS_FAULTS_FRAME_ID);
    (void)armpose_can_status_faults_pack(frames[2].data, &faults, CAN_FRAME_DLC);

    for (uint32_t i = 0; i < CAN_PUBLISH_STATUS_FRAMES; i++) {
        can_frame_seal(&frames[i]);
    }
    return changed;
}
