#include "app.h"

#include <stddef.h>
#include <string.h>

#include "saturating.h"


static estimator_output_t identity_output(void)
{
    return (estimator_output_t){
        .qs = QUAT_IDENTITY,
        .qe = QUAT_IDENTITY,
        .qw = QUAT_IDENTITY,
    };
}

static app_error_t configure(app_t *app, const app_settings_t *settings)
{
    if (app_settings_validate(settings) != APP_SETTINGS_OK) {
        return APP_ERROR_SETTINGS;
    }
    estimator_config_t estimator_config;
    sensor_frontend_config_t frontend_config;
    app_settings_apply(settings, &estimator_config, &frontend_config);
    /* Both validated before either is initialised, so a refusal leaves the running pair as
     * it was (init only validates and derives). */
    if (estimator_config_validate(&estimator_config) != ESTIMATOR_OK ||
        sensor_frontend_config_validate(&frontend_config) != SENSOR_FRONTEND_OK ||
        estimator_init(&app->estimator, &estimator_config) != ESTIMATOR_OK ||
        sensor_frontend_init(&app->frontend, &frontend_config) != SENSOR_FRONTEND_OK) {
        return APP_ERROR_INTERNAL;
    }
    app->settings = *settings;
    app->posture_countdown = 1u;
    app->status_countdown = 1u;
    return APP_OK;
}

app_error_t app_init(app_t *app, const app_settings_t *settings)
{
    *app = (app_t){
        .state = APP_STATE_BOOT,
        .last_output = identity_output(),
    };
    return configure(app, settings);
}

void app_start(app_t *app)
{
    if (app->state == APP_STATE_BOOT && app->frontend.ready) {
        app->state = APP_STATE_WAITING_POSE;
    }
}

app_error_t app_reconfigure(app_t *app, const app_settings_t *settings)
{
    if (app_settings_validate(settings) != APP_SETTINGS_OK) {
        return APP_ERROR_SETTINGS;
    }
    /* Rates and timeouts change nothing the estimator or front end holds: keep tracking. */
    const size_t model_bytes = offsetof(app_settings_t, posture_rate_hz);
    if (memcmp(settings, &app->settings, model_bytes) == 0) {
        app->settings = *settings;
        /* A faster rate applies from the next frame, not after the old period runs out. */
        uint32_t posture_period = APP_FRAME_RATE_HZ / settings->posture_rate_hz;
        uint32_t status_period = APP_FRAME_RATE_HZ / settings->status_rate_hz;
        if (app->posture_countdown > posture_period) {
            app->posture_countdown = posture_period;
        }
        if (app->status_countdown > status_period) {
            app->status_countdown = status_period;
        }
        return APP_OK;
    }
    app_error_t error = configure(app, settings);
    if (error == APP_OK) {
        saturating_add(&app->counters.restarts, 1u);
    }
    return error;
}

void app_reset_filter(app_t *app)
{
    estimator_reset(&app->estimator);
    saturating_add(&app->counters.restarts, 1u);
}

void app_set_hand_pose(app_t *app, vec3_t wrist_m, quat_t hand, uint64_t time_us)
{
    if (app->have_pose && time_us < app->pose_time_us) {
        saturating_add(&app->counters.poses_out_of_order, 1u);
        return;
    }
    app->have_pose = true;
    app->wrist_m = wrist_m;
    app->hand = hand;
    app->pose_time_us = time_us;
    saturating_add(&app->counters.poses_received, 1u);
}

static bool due(uint32_t *countdown, uint32_t rate_hz)
{
    if (--*countdown > 0u) {
        return false;
    }
    *countdown = APP_FRAME_RATE_HZ / rate_hz;
    return true;
}

/* Whether the frame follows the previous one; counts lost and out-of-order frames. */
static bool accept_frame(app_t *app, const hal_adc_frame_t *frame)
{
    if (app->have_frame) {
        uint32_t advance = frame->sequence - app->frame_sequence;
        if (advance == 0u || advance > 0x7fffffffu || frame->time_us <= app->frame_time_us) {
            saturating_add(&app->counters.frames_out_of_order, 1u);
            return false;
        }
        /* Frames the sampling chain dropped without a sequence number (a restart after an
         * ADC overrun, an interrupt late by more than a buffer lap) show as a time gap. */
        /* In 32 bits: a 64-bit division is a library call on the Cortex-M, every frame. A
         * gap beyond 71 minutes counts as that long. */
        uint64_t gap_us = frame->time_us - app->frame_time_us;
        uint32_t gap = gap_us > UINT32_MAX ? UINT32_MAX : (uint32_t)gap_us;
        uint32_t periods = gap / APP_FRAME_PERIOD_US +
                           (gap % APP_FRAME_PERIOD_US >= APP_FRAME_PERIOD_US / 2u ? 1u : 0u);
        saturating_add(&app->counters.frames_lost, periods > advance ? periods - 1u : advance - 1u);
    }
    app->have_frame = true;
    app->frame_sequence = frame->sequence;
    return true;
}

/* Runs the estimator on the frame's sample if the robot pose allows; returns whether it ran. */
static bool estimate(app_t *app, estimator_sample_t *sample, uint64_t time_us, float dt_s)
{
    if (!app->have_pose) {
        return false;
    }
    uint64_t age_us = time_us > app->pose_time_us ? time_us - app->pose_time_us : 0u;
    if (age_us > (uint64_t)app->settings.pose_fault_ms * 1000u) {
        if (!(app->faults & APP_FAULT_POSE_LOST)) {
            app->faults |= APP_FAULT_POSE_LOST;
            saturating_add(&app->counters.pose_losses, 1u);
        }
        return false;
    }
    if (app->faults & APP_FAULT_POSE_LOST) {
        /* The attitude drifted through the loss: start over from the fresh pose. */
        app->faults &= ~(uint32_t)APP_FAULT_POSE_LOST;
        estimator_reset(&app->estimator);
        saturating_add(&app->counters.restarts, 1u);
    }
    if (age_us > (uint64_t)app->settings.pose_stale_ms * 1000u) {
        sample->sensor_flags |= ESTIMATOR_INPUT_POSE_STALE;
        saturating_add(&app->counters.samples_pose_stale, 1u);
    }
    sample->dt_s = dt_s;
    sample->wrist_m = app->wrist_m;
    sample->hand = app->hand;
    bool was_mismatched = (app->last_output.flags & ESTIMATOR_FLAG_MODEL_MISMATCH) != 0u;
    uint32_t flags = estimator_update(&app->estimator, sample, &app->last_output);
    if ((flags & ESTIMATOR_FLAG_MODEL_MISMATCH) && !was_mismatched) {
        saturating_add(&app->counters.model_mismatches, 1u);
    }
    if (flags & ESTIMATOR_FLAG_INPUT_REJECTED) {
        saturating_add(&app->counters.samples_rejected, 1u);
    }
    if (flags & ESTIMATOR_FLAG_RESTARTED) {
        saturating_add(&app->counters.restarts, 1u);
    }
    return true;
}

void app_step(app_t *app, const hal_adc_frame_t *frame, app_step_result_t *result)
{
    *result = (app_step_result_t){.state = app->state, .faults = app->faults};
    saturating_add(&app->counters.frames, 1u);
    if (app->state == APP_STATE_BOOT) {
        result->output = app->last_output;
        return;
    }
    uint64_t previous_time_us = app->frame_time_us;
    bool first = !app->have_frame;
    if (!accept_frame(app, frame)) {
        result->output = app->last_output;
        return;
    }
    app->frame_time_us = frame->time_us;
    /* The difference is exact in integers; beyond 10 s it only needs to exceed the
     * estimator's restart gap. */
    uint64_t dt_us = first ? 0u : frame->time_us - previous_time_us;
    float dt_s = (float)(uint32_t)(dt_us < 10000000u ? dt_us : 10000000u) * 1e-6f;

    estimator_sample_t sample = {0};
    result->frontend_status = sensor_frontend_convert(&app->frontend, frame->sums, &sample);
    if (result->frontend_status & (SENSOR_FRONTEND_ACCEL_FAULT | SENSOR_FRONTEND_GYRO_FAULT)) {
        app->faults |= APP_FAULT_SENSOR;
        saturating_add(&app->counters.samples_sensor_fault, 1u);
    } else {
        app->faults &= ~(uint32_t)APP_FAULT_SENSOR;
    }
    result->estimated = estimate(app, &sample, frame->time_us, dt_s);
    if (result->estimated) {
        result->sample = sample;
    }

    if (app->faults != 0u) {
        app->state = APP_STATE_FAULT;
    } else if (!app->have_pose) {
        app->state = APP_STATE_WAITING_POSE;
    } else if (app->last_output.flags & ESTIMATOR_FLAG_TRACKING) {
        app->state = APP_STATE_TRACKING;
    } else {
        app->state = APP_STATE_INITIALISING;
    }
    result->state = app->state;
    result->faults = app->faults;
    result->output = app->last_output;
    result->publish_posture = due(&app->posture_countdown, app->settings.posture_rate_hz);
    result->publish_status = due(&app->status_countdown, app->settings.status_rate_hz);
}

const char *app_state_name(app_state_t state)
{
    switch (state) {
        case APP_STATE_BOOT:
            return "boot";
        case APP_STATE_WAITING_POSE:
            return "waiting-pose";
        case APP_STATE_INITIALISING:
            return "initialising";
        case APP_STATE_TRACKING:
            return "tracking";
        case APP_STATE_FAULT:
            return "fault";
    }
    return "unknown";
}
