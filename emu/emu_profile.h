/* The estimator's stage hook for the profiling build of the emulated target: force-included
 * (-include) into every firmware/ object of that build, so estimator.c's
 * ESTIMATOR_PROFILE_STAGE(stage) charges the instructions since the previous mark to
 * `stage`.
 *
 * The bookkeeping between the two counter reads is not charged to any stage; it is summed
 * in emu_profile_excluded so the caller can take it out of the whole step. What remains of
 * the hook in the charged stretches (the store of the mark, the load of the counter's
 * address: a few instructions per call) is measured by the profiling image
 * (emu/armpose_emu_profile.c) and subtracted per call. */
#ifndef ARMPOSE_EMU_PROFILE_H
#define ARMPOSE_EMU_PROFILE_H

#include <stdint.h>

#include "emu_counter.h"
#include "armpose/estimator.h"

typedef struct {
    uint32_t mark;       /* counter after the last hook (or the step start) */
    uint32_t last_entry; /* counter on entry to the last hook */
    uint32_t excluded;   /* bookkeeping this step, between entry and mark */
    uint32_t charged[ESTIMATOR_STAGE_COUNT];
    uint32_t calls[ESTIMATOR_STAGE_COUNT];
} emu_profile_t;

extern emu_profile_t emu_profile;

__attribute__((always_inline)) static inline void emu_profile_stage(estimator_stage_t stage)
{
    uint32_t entry = emu_counter_read();
    emu_profile.charged[stage] += entry - emu_profile.mark;
    emu_profile.calls[stage]++;
    emu_profile.excluded += emu_profile.mark - emu_profile.last_entry;
    emu_profile.last_entry = entry;
    /* Every store above before the second read, so they are not charged. */
    __asm__ volatile("" ::: "memory");
    emu_profile.mark = emu_counter_read();
}

#define ESTIMATOR_PROFILE_STAGE(stage) emu_profile_stage(stage)

#endif
