/* The estimator step over a session's SI columns, counted (emu_step_replay.h). */
#include "emu_step_replay.h"

#include <stdbool.h>
#include <stdint.h>

#include "emu_counter.h"
#include "emu_figure.h"
#include "emu_stat.h"
#include "stack_paint.h"

#ifdef EMU_PROFILE
#include "emu_step_profile.h"
#else
static inline void emu_step_profile_start(void)
{
}
static inline void emu_step_profile_begin(uint32_t start)
{
    (void)start;
}
static inline void emu_step_profile_measured(uint32_t whole)
{
    (void)whole;
}
static inline bool emu_step_profile_row(const session_stream_t *session,
                                        const session_values_t *row)
{
    (void)session;
    (void)row;
    return true;
}
#endif

/* What the step figure counts. */
#ifndef EMU_STEP_LABEL
#define EMU_STEP_LABEL "estimator_update, Cortex-M4F"
#endif

typedef struct {
    emu_stat_t step;
    uint32_t fit_max; /* the steps that ran the global initial fit: the longest */
    uint32_t step_stack_max;
    uint32_t program_stack_max;
} step_stats_t;

static step_stats_t stats;

int emu_step_replay(session_stream_t *session, estimator_t *estimator, emu_output_t *out,
                    emu_replay_counts_t *counts)
{
    session_values_t row;
    estimator_output_t posture;
    double previous_t = 0.0;
    uint32_t nonfinite = 0;
    session_status_t status;

    emu_step_profile_start();
    while ((status = session_stream_next(session, &row)) == SESSION_OK) {
        estimator_sample_t sample;
        session_sample_from_row(&row, &sample);
        if (counts->samples > 0) {
            /* dt as the host computes it: the difference of consecutive t in double. */
            double dt = row.value[SESSION_COL_T] - previous_t;
            sample.dt_s = dt < 1e30 ? (float)dt : 1e30f;
        }
        previous_t = row.value[SESSION_COL_T];

        /* Everything used since the last paint (reader, formatter, the last step). */
        uint32_t program = stack_high_water_bytes();
        if (program > stats.program_stack_max) {
            stats.program_stack_max = program;
        }
        uintptr_t top = stack_paint();
        bool was_started = estimator_started(estimator);

#ifdef ARMPOSE_ARITH_FIXED
        /* The fixed-point core alone: a board without an FPU feeds it in Q formats from its
         * front end, so the float conversions of this replay are not part of its step. */
        fx_estimator_sample_t fixed_sample;
        fx_estimator_output_t fixed_posture;
        fx_estimator_sample_from_float(&sample, &fixed_sample);
#endif
        uint32_t start = emu_counter_read();
        emu_step_profile_begin(start);
#ifdef ARMPOSE_ARITH_FIXED
        uint32_t flags = fx_estimator_update(&estimator->fixed, &fixed_sample, &fixed_posture);
        uint32_t whole = emu_counter_read() - start;
        fx_estimator_output_to_float(&fixed_posture, &posture);
#else
        uint32_t flags = estimator_update(estimator, &sample, &posture);
        uint32_t whole = emu_counter_read() - start;
#endif

        uint32_t depth = stack_used_below(top);
        if (depth > stats.step_stack_max) {
            stats.step_stack_max = depth;
        }
        /* A global fit happened when the estimator started here, or restarted after a gap
         * and fitted again within the same call. */
        bool fitted = estimator_started(estimator) &&
                      (!was_started || (flags & ESTIMATOR_FLAG_RESTARTED) != 0u);
        if (fitted) {
            if (whole > stats.fit_max) {
                stats.fit_max = whole;
            }
        } else {
            emu_stat_add(&stats.step, whole);
            emu_step_profile_measured(whole);
        }
        if (!emu_step_profile_row(session, &row)) {
            return EMU_EXIT_DATA;
        }
        counts->samples++;
        counts->rejected += (flags & ESTIMATOR_FLAG_INPUT_REJECTED) != 0;
        counts->gyro_only += (flags & ESTIMATOR_FLAG_GYRO_ONLY) != 0;
        counts->restarts += (flags & ESTIMATOR_FLAG_RESTARTED) != 0;

        emu_row_write_t written =
            emu_replay_write_row(session, out, row.value[SESSION_COL_T], &posture, &nonfinite);
        if (written == EMU_ROW_RANGE_ERROR) {
            return EMU_EXIT_DATA;
        }
        if (written == EMU_ROW_OUTPUT_FAILED) {
            break;
        }
    }
    return emu_replay_finish(session, status, out, nonfinite);
}

void emu_step_print_bench(void)
{
    emu_figure(EMU_FIGURE_PREFIX "step_instructions_mean", (int64_t)emu_stat_mean(&stats.step),
               "instructions (" EMU_STEP_LABEL ", -O2, QEMU -icount shift=0)");
    emu_figure(EMU_FIGURE_PREFIX "step_instructions_max", stats.step.max, "instructions");
    emu_figure(EMU_FIGURE_PREFIX "steps_measured", stats.step.count, "steps");
    emu_figure(EMU_FIGURE_PREFIX "initial_fit_instructions", stats.fit_max,
               "instructions (the first sample's global fit, not in the max)");
    emu_figure(EMU_FIGURE_PREFIX "step_stack_bytes", stats.step_stack_max,
               "bytes (estimator_update, deepest painted use)");
    emu_figure(EMU_FIGURE_PREFIX "stack_high_water_bytes", stats.program_stack_max,
               "bytes (whole emulated program, painted)");
    emu_figure(EMU_FIGURE_PREFIX "stack_size_bytes", stack_size_bytes(), "bytes");
}
