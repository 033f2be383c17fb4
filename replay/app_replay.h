/* The board application (firmware/app/app.h) replayed on a session's raw ADC columns: what
 * the ADC mode of both replays does per row (host_sim/armpose_sim.c and emu/emu_replay.c,
 * --adc). It lives here, linked by both builds, so that tests/python/test_target.py compares
 * the same sequence of application calls and the same summary text on both platforms.
 *
 * Per row i (0-based), in order: the row's robot pose (wrist, hand) at the row's time, then
 * one frame {sums = the adc_* values, sequence = i + 1, time_us = the row's t rounded to the
 * microsecond (replay_frame.h)} through app_step. The pose and the frame carry the same time,
 * so the pose is never stale; frames are never lost. app_start is called once, before the
 * first row.
 *
 * Portable C99, no allocation, no stdio: the caller owns the state and prints. */
#ifndef ARMPOSE_APP_REPLAY_H
#define ARMPOSE_APP_REPLAY_H

#include <stddef.h>
#include <stdint.h>

#include "app.h"
#include "armpose/check_result.h"

typedef struct {
    app_t app;
    uint32_t rows;
    uint32_t gyro_only; /* rows whose estimator step ran gyro-only */
} app_replay_t;

/* app_init with the settings, then app_start. On an error the replay is unusable. */
ARMPOSE_CHECK_RESULT
app_error_t app_replay_init(app_replay_t *replay, const app_settings_t *settings);

/* One session row: pose, then frame. *result is app_step's; result->output is the posture
 * to write (the last one the estimator produced, repeated while it does not run). */
void app_replay_row(app_replay_t *replay, uint64_t time_us, const uint32_t sums[HAL_ADC_CHANNELS],
                    vec3_t wrist_m, quat_t hand, app_step_result_t *result);

/* app_replay_row in the pieces around its app_step, for a caller that times the step on
 * its own (emu/armpose_emu_board.c, --adc --bench); app_replay_row is exactly
 *   app_replay_begin_row(replay, time_us, sums, wrist_m, hand, &frame);
 *   app_step(&replay->app, &frame, result);
 *   app_replay_end_row(replay, result);
 * begin sets the row's pose and builds its frame, end counts the row. */
void app_replay_begin_row(app_replay_t *replay, uint64_t time_us,
                          const uint32_t sums[HAL_ADC_CHANNELS], vec3_t wrist_m, quat_t hand,
                          hal_adc_frame_t *frame);
void app_replay_end_row(app_replay_t *replay, const app_step_result_t *result);

/* Longest summary line, terminator included. */
#define APP_REPLAY_SUMMARY_MAX 400u

/* The end-of-run summary, two lines, each NUL-terminated without a newline; both return the
 * length. The first has the SI mode's wording (host_sim/armpose_sim.c):
 *   "N samples, R rejected, G gyro-only, X restarts"
 * the second the application's final state, faults and every app_counters_t field:
 *   "app: state=tracking faults=none frames=N frames_lost=0 ... restarts=0" */
size_t app_replay_summary_counts(const app_replay_t *replay, char out[APP_REPLAY_SUMMARY_MAX]);
size_t app_replay_summary_app(const app_replay_t *replay, char out[APP_REPLAY_SUMMARY_MAX]);

#endif
