#include "calibration_link.h"

#include <math.h>
#include <string.h>

#include "generated/armpose_can.h"
#include "can_frame_guard.h"

/* The scaled signals are 20 bits signed: raw -524288 is left unused, as the protocol's
 * other signed signals leave their minimum. */
#define RAW_LIMIT 524287.0f

/* Limit a physical value to the signal's range before the generated encoder sees it: its
 * float to integer conversion is undefined beyond the integer's range. */
static float limited(float value, float lsb, uint32_t *changed)
{
    float limit = RAW_LIMIT * lsb;
    if (!isfinite(value)) {
        ++*changed;
        return 0.0f;
    }
    if (value > limit) {
        *changed += value > limit + 0.5f * lsb ? 1u : 0u;
        return limit;
    }
    if (value < -limit) {
        *changed += value < -limit - 0.5f * lsb ? 1u : 0u;
        return -limit;
    }
    return value;
}

static float limited_unsigned(float value, float limit, uint32_t *changed)
{
    if (!isfinite(value) || value < 0.0f) {
        ++*changed;
        return 0.0f;
    }
    if (value > limit) {
        ++*changed;
        return limit;
    }
    return value;
}

static uint32_t at_most(uint32_t value, uint32_t limit, uint32_t *changed)
{
    if (value > limit) {
        ++*changed;
        return limit;
    }
    return value;
}

static void start_frame(hal_can_frame_t *frame, uint32_t id)
{
    memset(frame, 0, sizeof *frame);
    frame->id = id;
    frame->dlc = CAN_FRAME_DLC;
}

uint32_t calibration_link_encode_status(const can_calibration_status_t *status, uint8_t counter,
                                        hal_can_frame_t *frame)
{
    uint32_t changed = 0;
    struct armpose_can_calibration_status_t m;
    armpose_can_calibration_status_init(&m);
    m.calibration_state = (uint8_t)at_most(status->state, CAN_CALIBRATION_RESULT, &changed);
    m.verdict = (uint8_t)at_most(status->verdict, CAN_CALIBRATION_VERDICT_POOR, &changed);
    m.reasons = (uint16_t)(status->reasons & 0xffffu);
    m.collected = armpose_can_calibration_status_collected_encode(
        limited_unsigned(status->collected_s, 655.35f, &changed));
    m.target = (uint8_t)at_most(status->target_s, 255u, &changed);
    m.counter = (uint8_t)(counter & CAN_FRAME_COUNTER_MASK);
    start_frame(frame, CALIBRATION_LINK_STATUS_ID);
    (void)armpose_can_calibration_status_pack(frame->data, &m, CAN_FRAME_DLC);
    can_frame_seal(frame);
    return changed;
}

static void fill_values(struct armpose_can_calibration_result_t *m, uint32_t page, const float *v,
                        uint32_t *changed)
{
    switch (page) {
        case 0u:
            m->upper_arm = armpose_can_calibration_result_upper_arm_encode(
                limited(v[0], armpose_can_calibration_result_upper_arm_decode(1), changed));
            m->forearm = armpose_can_calibration_result_forearm_encode(
                limited(v[1], armpose_can_calibration_result_forearm_decode(1), changed));
            break;
        case 1u:
            m->shoulder_x = armpose_can_calibration_result_shoulder_x_encode(
                limited(v[2], armpose_can_calibration_result_shoulder_x_decode(1), changed));
            m->shoulder_y = armpose_can_calibration_result_shoulder_y_encode(
                limited(v[3], armpose_can_calibration_result_shoulder_y_decode(1), changed));
            break;
        case 2u:
            m->shoulder_z = armpose_can_calibration_result_shoulder_z_encode(
                limited(v[4], armpose_can_calibration_result_shoulder_z_decode(1), changed));
            m->mount_q0 = armpose_can_calibration_result_mount_q0_encode(
                limited(v[5], armpose_can_calibration_result_mount_q0_decode(1), changed));
            break;
        case 3u:
            m->mount_q1 = armpose_can_calibration_result_mount_q1_encode(
                limited(v[6], armpose_can_calibration_result_mount_q1_decode(1), changed));
            m->mount_q2 = armpose_can_calibration_result_mount_q2_encode(
                limited(v[7], armpose_can_calibration_result_mount_q2_decode(1), changed));
            break;
        case 4u:
            m->mount_q3 = armpose_can_calibration_result_mount_q3_encode(
                limited(v[8], armpose_can_calibration_result_mount_q3_decode(1), changed));
            m->accel_ax = armpose_can_calibration_result_accel_ax_encode(
                limited(v[9], armpose_can_calibration_result_accel_ax_decode(1), changed));
            break;
        case 5u:
            m->accel_ay = armpose_can_calibration_result_accel_ay_encode(
                limited(v[10], armpose_can_calibration_result_accel_ay_decode(1), changed));
            m->accel_az = armpose_can_calibration_result_accel_az_encode(
                limited(v[11], armpose_can_calibration_result_accel_az_decode(1), changed));
            break;
        case 6u:
            m->accel_bx = armpose_can_calibration_result_accel_bx_encode(
                limited(v[12], armpose_can_calibration_result_accel_bx_decode(1), changed));
            m->accel_by = armpose_can_calibration_result_accel_by_encode(
                limited(v[13], armpose_can_calibration_result_accel_by_decode(1), changed));
            break;
        case 7u:
            m->accel_bz = armpose_can_calibration_result_accel_bz_encode(
                limited(v[14], armpose_can_calibration_result_accel_bz_decode(1), changed));
            m->gyro_bias_x = armpose_can_calibration_result_gyro_bias_x_encode(
                limited(v[15], armpose_can_calibration_result_gyro_bias_x_decode(1), changed));
            break;
        case 8u:
            m->gyro_bias_y = armpose_can_calibration_result_gyro_bias_y_encode(
                limited(v[16], armpose_can_calibration_result_gyro_bias_y_decode(1), changed));
            m->gyro_bias_z = armpose_can_calibration_result_gyro_bias_z_encode(
                limited(v[17], armpose_can_calibration_result_gyro_bias_z_decode(1), changed));
            break;
        case 9u:
            m->time_offset = armpose_can_calibration_result_time_offset_encode(
                limited(v[18], armpose_can_calibration_result_time_offset_decode(1), changed));
            m->sd_upper_arm = armpose_can_calibration_result_sd_upper_arm_encode(
                limited(v[19], armpose_can_calibration_result_sd_upper_arm_decode(1), changed));
            break;
        case 10u:
            m->sd_forearm = armpose_can_calibration_result_sd_forearm_encode(
                limited(v[20], armpose_can_calibration_result_sd_forearm_decode(1), changed));
            m->sd_shoulder_x = armpose_can_calibration_result_sd_shoulder_x_encode(
                limited(v[21], armpose_can_calibration_result_sd_shoulder_x_decode(1), changed));
            break;
        case 11u:
            m->sd_shoulder_y = armpose_can_calibration_result_sd_shoulder_y_encode(
                limited(v[22], armpose_can_calibration_result_sd_shoulder_y_decode(1), changed));
            m->sd_shoulder_z = armpose_can_calibration_result_sd_shoulder_z_encode(
                limited(v[23], armpose_can_calibration_result_sd_shoulder_z_decode(1), changed));
            break;
        case 12u:
            m->sd_mount_q0 = armpose_can_calibration_result_sd_mount_q0_encode(
                limited(v[24], armpose_can_calibration_result_sd_mount_q0_decode(1), changed));
            m->sd_mount_q1 = armpose_can_calibration_result_sd_mount_q1_encode(
                limited(v[25], armpose_can_calibration_result_sd_mount_q1_decode(1), changed));
            break;
        case 13u:
            m->sd_mount_q2 = armpose_can_calibration_result_sd_mount_q2_encode(
                limited(v[26], armpose_can_calibration_result_sd_mount_q2_decode(1), changed));
            m->sd_mount_q3 = armpose_can_calibration_result_sd_mount_q3_encode(
                limited(v[27], armpose_can_calibration_result_sd_mount_q3_decode(1), changed));
            break;
        case 14u:
            m->sd_accel_ax = armpose_can_calibration_result_sd_accel_ax_encode(
                limited(v[28], armpose_can_calibration_result_sd_accel_ax_decode(1), changed));
            m->sd_accel_ay = armpose_can_calibration_result_sd_accel_ay_encode(
                limited(v[29], armpose_can_calibration_result_sd_accel_ay_decode(1), changed));
            break;
        case 15u:
            m->sd_accel_az = armpose_can_calibration_result_sd_accel_az_encode(
                limited(v[30], armpose_can_calibration_result_sd_accel_az_decode(1), changed));
            m->sd_accel_bx = armpose_can_calibration_result_sd_accel_bx_encode(
                limited(v[31], armpose_can_calibration_result_sd_accel_bx_decode(1), changed));
            break;
        case 16u:
            m->sd_accel_by = armpose_can_calibration_result_sd_accel_by_encode(
                limited(v[32], armpose_can_calibration_result_sd_accel_by_decode(1), changed));
            m->sd_accel_bz = armpose_can_calibration_result_sd_accel_bz_encode(
                limited(v[33], armpose_can_calibration_result_sd_accel_bz_decode(1), changed));
            break;
        case 17u:
            m->sd_gyro_bias_x = armpose_can_calibration_result_sd_gyro_bias_x_encode(
                limited(v[34], armpose_can_calibration_result_sd_gyro_bias_x_decode(1), changed));
            m->sd_gyro_bias_y = armpose_can_calibration_result_sd_gyro_bias_y_encode(
                limited(v[35], armpose_can_calibration_result_sd_gyro_bias_y_decode(1), changed));
            break;
        case 18u:
            m->sd_gyro_bias_z = armpose_can_calibration_result_sd_gyro_bias_z_encode(
                limited(v[36], armpose_can_calibration_result_sd_gyro_bias_z_decode(1), changed));
            m->sd_time_offset = armpose_can_calibration_result_sd_time_offset_encode(
                limited(v[37], armpose_can_calibration_result_sd_time_offset_decode(1), changed));
            break;
        default:
            break;
    }
}

uint32_t calibration_link_encode_page(const can_calibration_values_t *values, uint32_t page,
                                      uint8_t counter, hal_can_frame_t *frame)
{
    uint32_t changed = 0;
    float v[2u * CALIBRATION_LINK_VALUES];
    memcpy(v, values->value, sizeof values->value);
    memcpy(&v[CALIBRATION_LINK_VALUES], values->deviation, sizeof values->deviation);
    struct armpose_can_calibration_result_t m;
    armpose_can_calibration_result_init(&m);
    m.page = (uint8_t)(page < CALIBRATION_LINK_PAGES ? page : 0u);
    if (m.page < CALIBRATION_LINK_VALUE_PAGES) {
        fill_values(&m, m.page, v, &changed);
    } else if (m.page == CALIBRATION_LINK_COUNTS_PAGE) {
        m.samples_used = at_most(values->samples_used, 1048575u, &changed);
        m.windows_used = (uint16_t)at_most(values->windows_used, 4095u, &changed);
        m.iterations = (uint8_t)at_most(values->iterations, 255u, &changed);
    } else {
        m.residual = armpose_can_calibration_result_residual_encode(
            limited_unsigned(values->residual_rad, 1.048575f, &changed));
    }
    m.counter = (uint8_t)(counter & CAN_FRAME_COUNTER_MASK);
    start_frame(frame, CALIBRATION_LINK_RESULT_ID);
    (void)armpose_can_calibration_result_pack(frame->data, &m, CAN_FRAME_DLC);
    can_frame_seal(frame);
    return changed;
}
