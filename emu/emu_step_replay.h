/* The SI replay of the emulated images: every session row through the estimator, the step
 * counted with the instruction counter under -icount shift=0 (emu_counter.h) and its stack
 * measured (the free stack is re-painted before every step). The profiling images compile
 * the same loop with the stage bookkeeping of emu_step_profile.h around the step. */
#ifndef ARMPOSE_EMU_STEP_REPLAY_H
#define ARMPOSE_EMU_STEP_REPLAY_H

#include "emu_replay.h"

int emu_step_replay(session_stream_t *session, estimator_t *estimator, emu_output_t *out,
                    emu_replay_counts_t *counts);

/* Instructions per estimator_update (mean and max over every step after the one that runs
 * the global initial fit, which is reported on its own), the step's deepest stack and the
 * whole program's high-water mark. */
void emu_step_print_bench(void);

#endif
