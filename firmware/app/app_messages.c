#include "app_messages.h"

#include <stddef.h>
#include <string.h>

#include "saturating.h"

can_posture_t app_posture_message(const app_step_result_t *result)
{
    const estimator_output_t *out = &result->output;
    can_posture_t posture = {
        .shoulder = out->qs,
        .wrist = out->qw,
        .estimator_flags = out->flags,
        .app_state = (uint8_t)result->state,
    };
    memcpy(posture.theta_rad, out->theta_rad, sizeof posture.theta_rad);
    return posture;
}

can_status_t app_status_message(const app_t *app, const app_step_result_t *result,
                                const can_reject_counters_t *rejects, bool config_from_flash,
                                const hal_can_status_t *bus)
{
    const app_counters_t *c = &app->counters;
    uint32_t lost = c->frames_lost;
    saturating_add(&lost, c->frames_out_of_order);
    return (can_status_t){
        .gyro_bias_radps = result->output.gyro_bias_radps,
        .rejected_can_frames = can_reject_counters_frames(rejects),
        .rejected_samples = c->samples_rejected,
        .lost_adc_frames = lost,
        .incomplete_poses = rejects->count[CAN_REJECT_ORPHAN_HALF],
        .frontend_status = result->frontend_status,
        .pose_stale = (result->output.flags & ESTIMATOR_FLAG_POSE_STALE) != 0u,
        .pose_fault = (result->faults & APP_FAULT_POSE_LOST) != 0u,
        .config_from_flash = config_from_flash,
        .can_error_passive = bus != NULL && bus->error_passive,
        .can_bus_off_seen = bus != NULL && bus->bus_off_events > 0u,
    };
}

can_calibration_status_t app_calibration_status_message(const app_calibration_t *calibration)
{
    can_calibration_status_t status = {
        .state = (uint8_t)calibration->state,
        .verdict = CAN_CALIBRATION_VERDICT_NONE,
        .collected_s = app_calibration_collected_s(calibration),
        .target_s = calibration->state == APP_CALIBRATION_IDLE
                        ? 0u
                        : (uint32_t)(calibration->target_s + 0.5f),
    };
    if (calibration->state == APP_CALIBRATION_RESULT) {
        bool good = calibration_good(&calibration->result);
        status.verdict = good ? CAN_CALIBRATION_VERDICT_GOOD : CAN_CALIBRATION_VERDICT_POOR;
        status.reasons = calibration->result.reasons;
    }
    return status;
}

static void parameter_values(const calibration_parameters_t *p, float v[CALIBRATION_LINK_VALUES])
{
    const float values[CALIBRATION_LINK_VALUES] = {
        p->upper_arm_m,       p->forearm_m,         p->shoulder_m.x,  p->shoulder_m.y,
        p->shoulder_m.z,      p->mount.w,           p->mount.x,       p->mount.y,
        p->mount.z,           p->accel_a_m.x,       p->accel_a_m.y,   p->accel_a_m.z,
        p->accel_b_m.x,       p->accel_b_m.y,       p->accel_b_m.z,   p->gyro_bias_radps.x,
        p->gyro_bias_radps.y, p->gyro_bias_radps.z, p->time_offset_s,
    };
    memcpy(v, values, sizeof values);
}

can_calibration_values_t app_calibration_values_message(const calibration_result_t *result)
{
    can_calibration_values_t values = {
        .samples_used = result->samples_used,
        .windows_used = result->windows_used,
        .iterations = result->iterations,
        .residual_rad = result->residual_rad,
    };
    parameter_values(&result->value, values.value);
    parameter_values(&result->uncertainty, values.deviation);
    return values;
}
