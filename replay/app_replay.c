/* The board application on a session's ADC columns: see app_replay.h. */
#include "app_replay.h"

#include <string.h>

#include "number_text.h"

app_error_t app_replay_init(app_replay_t *replay, const app_settings_t *settings)
{
    memset(replay, 0, sizeof *replay);
    app_error_t error = app_init(&replay->app, settings);
    if (error == APP_OK) {
        app_start(&replay->app);
    }
    return error;
}

/* The halves of a row, inlined into app_replay_row and wrapped for the callers that time
 * app_step on their own. The pose goes by pointer: copied by value, the inlined structs
 * grew app_replay_row by 24 bytes on the target, which the image's memory figures show. */
static inline void begin_row(app_replay_t *replay, uint64_t time_us,
                             const uint32_t sums[HAL_ADC_CHANNELS], const vec3_t *wrist_m,
                             const quat_t *hand, hal_adc_frame_t *frame)
{
    memcpy(frame->sums, sums, sizeof frame->sums);
    /* Wraps after 2^32 rows, as the board's counter does; the application takes the
     * difference modulo 2^32. */
    frame->sequence = replay->rows + 1u;
    frame->time_us = time_us;
    app_set_hand_pose(&replay->app, *wrist_m, *hand, time_us);
}

static inline void end_row(app_replay_t *replay, const app_step_result_t *result)
{
    replay->rows++;
    if (result->estimated && (result->output.flags & ESTIMATOR_FLAG_GYRO_ONLY) != 0u) {
        replay->gyro_only++;
    }
}

void app_replay_row(app_replay_t *replay, uint64_t time_us, const uint32_t sums[HAL_ADC_CHANNELS],
                    vec3_t wrist_m, quat_t hand, app_step_result_t *result)
{
    hal_adc_frame_t frame;
    begin_row(replay, time_us, sums, &wrist_m, &hand, &frame);
    app_step(&replay->app, &frame, result);
    end_row(replay, result);
}

void app_replay_begin_row(app_replay_t *replay, uint64_t time_us,
                          const uint32_t sums[HAL_ADC_CHANNELS], vec3_t wrist_m, quat_t hand,
                          hal_adc_frame_t *frame)
{
    begin_row(replay, time_us, sums, &wrist_m, &hand, frame);
}

void app_replay_end_row(app_replay_t *replay, const app_step_result_t *result)
{
    end_row(replay, result);
}

/* ---------------------------------------------------------------------------------------
 * Summary: built by hand, since the target has no printf worth linking. */

typedef struct {
    char *out;
    size_t used;
} text_t;

static void put_text(text_t *text, const char *piece)
{
    size_t length = strlen(piece);
    size_t room = APP_REPLAY_SUMMARY_MAX - 1u - text->used;
    if (length > room) {
        length = room;
    }
    memcpy(text->out + text->used, piece, length);
    text->used += length;
}

static void put_unsigned(text_t *text, uint32_t value)
{
    char digits[NUMBER_TEXT_UNSIGNED_MAX + 1u];
    digits[number_text_format_unsigned(digits, value)] = '\0';
    put_text(text, digits);
}

static void put_counter(text_t *text, const char *name, uint32_t value)
{
    put_text(text, " ");
    put_text(text, name);
    put_text(text, "=");
    put_unsigned(text, value);
}

size_t app_replay_summary_counts(const app_replay_t *replay, char out[APP_REPLAY_SUMMARY_MAX])
{
    const app_counters_t *c = &replay->app.counters;
    text_t text = {out, 0u};

    put_unsigned(&text, replay->rows);
    put_text(&text, " samples, ");
    put_unsigned(&text, c->samples_rejected);
    put_text(&text, " rejected, ");
    put_unsigned(&text, replay->gyro_only);
    put_text(&text, " gyro-only, ");
    put_unsigned(&text, c->restarts);
    put_text(&text, " restarts");
    out[text.used] = '\0';
    return text.used;
}

size_t app_replay_summary_app(const app_replay_t *replay, char out[APP_REPLAY_SUMMARY_MAX])
{
    const app_t *app = &replay->app;
    const app_counters_t *c = &app->counters;
    text_t text = {out, 0u};

    put_text(&text, "app: state=");
    put_text(&text, app_state_name(app->state));
    put_text(&text, " faults=");
    if (app->faults == 0u) {
        put_text(&text, "none");
    } else {
        bool sensor = (app->faults & APP_FAULT_SENSOR) != 0u;
        put_text(&text, sensor ? "sensor" : "");
        if ((app->faults & APP_FAULT_POSE_LOST) != 0u) {
            put_text(&text, sensor ? ",pose-lost" : "pose-lost");
        }
    }
    put_counter(&text, "frames", c->frames);
    put_counter(&text, "frames_lost", c->frames_lost);
    put_counter(&text, "frames_out_of_order", c->frames_out_of_order);
    put_counter(&text, "samples_rejected", c->samples_rejected);
    put_counter(&text, "samples_pose_stale", c->samples_pose_stale);
    put_counter(&text, "samples_sensor_fault", c->samples_sensor_fault);
    put_counter(&text, "poses_received", c->poses_received);
    put_counter(&text, "poses_out_of_order", c->poses_out_of_order);
    put_counter(&text, "pose_losses", c->pose_losses);
    put_counter(&text, "restarts", c->restarts);
    put_counter(&text, "model_mismatches", c->model_mismatches);
    out[text.used] = '\0';
    return text.used;
}
