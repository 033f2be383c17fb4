/* Mean and maximum of instruction counts, for the emulated target's benchmarks
 * (emu_step_replay.c, armpose_emu_profile.c, emu_board_bench.c). The sum is 64-bit: 20,000
 * steps of ~15,000 instructions already pass 2^28, and a long session would wrap a 32-bit
 * sum. */
#ifndef ARMPOSE_EMU_STAT_H
#define ARMPOSE_EMU_STAT_H

#include <stdint.h>

typedef struct {
    uint64_t sum;
    uint32_t max;
    uint32_t count;
} emu_stat_t;

static inline void emu_stat_add(emu_stat_t *stat, uint32_t value)
{
    stat->sum += value;
    stat->count++;
    if (value > stat->max) {
        stat->max = value;
    }
}

/* Rounded to the nearest; 0 for no values. */
static inline uint64_t emu_stat_mean(const emu_stat_t *stat)
{
    return stat->count > 0 ? (stat->sum + stat->count / 2u) / stat->count : 0u;
}

#endif
