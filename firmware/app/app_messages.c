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
