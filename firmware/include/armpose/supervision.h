/* The estimator's supervision, free of arithmetic, shared by both pipelines (estimator.c in
 * float, fixed/fixed_estimator.c in Q formats): which gyro axes a step may use, whether the
 * attitude fit is gated, and the status word (estimator_types.h). Each pipeline judges a
 * sample in its own numbers (is a reading beyond its limit? is |g| off? is the hold-off still
 * running?) and hands the judgements here, so that the decisions that follow from them (the
 * gyro axes, the gate, the restart, waiting and accepted steps) and the flags those raise
 * are written once. What a pipeline decides from its own numbers alone (a gap too long, a
 * reading beyond its limit, a wrist out of reach, a fit it cannot use) it flags itself.
 *
 * Static inline: both pipelines call these on every 1 kHz step, and the target images are
 * not optimised across files; inline, the calls cost what the code did when it was written
 * out in each pipeline. */
#ifndef ARMPOSE_SUPERVISION_H
#define ARMPOSE_SUPERVISION_H

#include <stdbool.h>
#include <stdint.h>

#include "armpose/estimator_types.h"

typedef struct {
    uint32_t last_flags; /* of the last accepted sample */
    bool gyro_was_in_range[3];
} supervision_t;

static inline void supervision_reset(supervision_t *supervision)
{
    supervision->last_flags = 0;
    for (int i = 0; i < 3; i++) {
        supervision->gyro_was_in_range[i] = true;
    }
}

/* A rejected sample keeps the state it found and says so; before the first fit the
 * estimator is initialising, whatever it is given. A model mismatch persists too: a
 * rejected sample says nothing against it. */
static inline uint32_t supervision_rejected(const supervision_t *supervision, bool started)
{
    uint32_t kept =
        started ? supervision->last_flags & (ESTIMATOR_FLAG_INITIALISING | ESTIMATOR_FLAG_TRACKING |
                                             ESTIMATOR_FLAG_MODEL_MISMATCH)
                : ESTIMATOR_FLAG_INITIALISING;
    return kept | ESTIMATOR_FLAG_INPUT_REJECTED;
}

/* The saturation the front end saw (the raw ADC at its rails) carries into the status. */
static inline uint32_t supervision_front_end_flags(uint32_t sensor_flags)
{
    return sensor_flags & (ESTIMATOR_FLAG_ACCEL_SATURATED | ESTIMATOR_FLAG_GYRO_SATURATED);
}

/* below_limit: each gyro reading below the saturation limit, as the pipeline judged it.
 * An axis the front end marked unusable is out of range whatever it reads. The filter
 * inversion differences each sample against the previous one, so after a saturated (or
 * faulted) reading the axis stays out of the update one sample more: usable needs both.
 * Returns ESTIMATOR_FLAG_GYRO_SATURATED if any axis is out of range now. */
static inline uint32_t supervision_gyro_axes(supervision_t *supervision, uint32_t sensor_flags,
                                             const bool below_limit[3], bool usable[3])
{
    const bool in_range[3] = {below_limit[0] && !(sensor_flags & ESTIMATOR_INPUT_GYRO_X_UNUSABLE),
                              below_limit[1] && !(sensor_flags & ESTIMATOR_INPUT_GYRO_Y_UNUSABLE),
                              below_limit[2] && !(sensor_flags & ESTIMATOR_INPUT_GYRO_Z_UNUSABLE)};
    uint32_t saturated =
        in_range[0] && in_range[1] && in_range[2] ? 0u : ESTIMATOR_FLAG_GYRO_SATURATED;
    for (int i = 0; i < 3; i++) {
        usable[i] = in_range[i] && supervision->gyro_was_in_range[i];
        supervision->gyro_was_in_range[i] = in_range[i];
    }
    return saturated;
}

/* The condition that closes the gate (and restarts its hold-off): an accelerometer at its
 * rails, or the two-point gravity's magnitude too far from g for the reading to be gravity. */
static inline bool supervision_gate_condition(uint32_t flags, bool gravity_off)
{
    return (flags & ESTIMATOR_FLAG_ACCEL_SATURATED) != 0 || gravity_off;
}

/* Whether the attitude fit is skipped this step (gyro-only). holding: the hold-off set by
 * the last gate condition has time left. A stale robot pose still drives the elbow and
 * hand but never the attitude: its old wrist would pull the fit away. */
static inline bool supervision_gated(bool gate_enabled, bool gate_condition, bool holding,
                                     uint32_t sensor_flags, uint32_t *flags)
{
    bool gated = gate_enabled && (gate_condition || holding);
    if (sensor_flags & ESTIMATOR_INPUT_POSE_STALE) {
        *flags |= ESTIMATOR_FLAG_POSE_STALE;
        gated = true;
    }
    return gated;
}

/* A filter state that is not a pose starts again from the sample's own fit: that step is
 * a restart, not a gyro-only one. */
static inline uint32_t supervision_restarted(uint32_t flags)
{
    return (flags & ~(uint32_t)ESTIMATOR_FLAG_GYRO_ONLY) | ESTIMATOR_FLAG_RESTARTED;
}

/* Not started and gated: no attitude to start from; the estimator waits. */
static inline uint32_t supervision_waiting(uint32_t flags)
{
    return flags | ESTIMATOR_FLAG_INITIALISING | ESTIMATOR_FLAG_GYRO_ONLY;
}

/* The status word of an accepted sample, remembered for the rejected ones that follow. */
static inline uint32_t supervision_accepted(supervision_t *supervision, uint32_t flags,
                                            bool settled, bool mismatch, bool gimbal_shoulder,
                                            bool gimbal_wrist)
{
    flags |= settled ? ESTIMATOR_FLAG_TRACKING : ESTIMATOR_FLAG_INITIALISING;
    if (mismatch) {
        flags |= ESTIMATOR_FLAG_MODEL_MISMATCH;
    }
    if (gimbal_shoulder) {
        flags |= ESTIMATOR_FLAG_GIMBAL_THETA2;
    }
    if (gimbal_wrist) {
        flags |= ESTIMATOR_FLAG_GIMBAL_THETA6;
    }
    supervision->last_flags = flags;
    return flags;
}

#endif
