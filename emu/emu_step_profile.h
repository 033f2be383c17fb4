/* The stage bookkeeping the profiling images add around each estimator step of
 * emu_step_replay.c (emu/armpose_emu_profile.c): the stage hook's counters cleared and marked
 * at the step's start, the stages' shares taken after it, and the sensor front end's cost on
 * the same row. */
#ifndef ARMPOSE_EMU_STEP_PROFILE_H
#define ARMPOSE_EMU_STEP_PROFILE_H

#include <stdbool.h>
#include <stdint.h>
#include <string.h>

#include "emu_profile.h"
#include "session_stream.h"

/* Before the first row. */
void emu_step_profile_start(void);

/* Inside the counted window, right after its first reading. */
__attribute__((always_inline)) static inline void emu_step_profile_begin(uint32_t start)
{
    memset(&emu_profile, 0, sizeof emu_profile);
    emu_profile.mark = emu_profile.last_entry = start;
}

/* After a step that did not run the global fit, with its whole count. */
void emu_step_profile_measured(uint32_t whole);

/* After every step: the front end on the row's adc_* sums. false (reported) if a sum is not
 * a count. */
bool emu_step_profile_row(const session_stream_t *session, const session_values_t *row);

#endif
