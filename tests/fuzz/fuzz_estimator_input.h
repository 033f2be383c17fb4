/* The sample sequences of the two estimator targets (fuzz_estimator_float.c,
 * fuzz_estimator_fixed.c): both decode the same bytes into the same float samples, so that
 * an input found on one arithmetic replays on the other.
 *
 * Input: one header byte, then records until the input ends.
 *   header  bits 0..2  configuration variant (fuzz_estimator_input.c)
 *           bit 3      settle time 20 ms, so that TRACKING is a few samples away
 *           bits 4..5  the arm's resting posture (fuzz_estimator_input.c)
 *           bit 6      both points 4 cm off the axis: the lever-arm compensation runs
 *           bit 7      the board turned on the arm and the shoulder away from the robot's
 *                      origin (resting_mount, resting_shoulder of tests/support)
 *   record  [control] [flags] [repeat]? [raw flags: 4]? [raw dt: 4]? change*
 *     control bits 0..3  dt class (below); bits 4..6 number of changes; bit 7 a repeat byte
 *                        follows: the sample is given 1 + repeat times
 *     flags   bit 0 ESTIMATOR_FLAG_ACCEL_SATURATED, bit 1 ESTIMATOR_FLAG_GYRO_SATURATED,
 *             bits 2..4 ESTIMATOR_INPUT_GYRO_X/Y/Z_UNUSABLE, bit 5 ESTIMATOR_INPUT_POSE_STALE,
 *             bit 6 FX_ESTIMATOR_INPUT_UNREPRESENTABLE, bit 7 a raw 32-bit word follows and
 *             is xored in (any bit at all)
 *     dt class 0 zero, 1 1e-10, 2 subnormal, 3 -1 ms, 4 NaN, 5 +inf, 6 -inf, 7 and 8 1 ms,
 *             9 1 ms +-50% jitter, 10 just below max_gap_s, 11 beyond it, 12 50 us, 13 100 us,
 *             14 1e30, 15 raw bits (4 bytes)
 *     change  [target] [how] [argument]?
 *       target bits 0..4: 0..15 one value (gyro x y z, accel A x y z, accel B x y z, wrist
 *              x y z, hand w x y z), 16 the hand quaternion scaled (any norm), 17 the wrist
 *              scaled, 18 both accelerometers scaled, 19 the gyro vector scaled, 20..31 as
 *              target - 20; bit 7: the change stays for the following records as well
 *       how    bits 0..3: 0 NaN, 1 +inf, 2 -inf, 3 and 4 a subnormal of either sign, 5 +0,
 *              6 -0, 7 +-1e18, 8 +-FLT_MAX, 9 +-1e-30, 10 raw bits (4 bytes), 11..13 plus
 *              a signed byte times 1e-4, 1e-2, 1 (an argument byte), 14 times 2^(how/16 - 8),
 *              15 (how/16 - 8) / 4; the sign of 7..9 is bit 4. A scaled target takes the same
 *              classes as a factor: the perturbations are then around 1.
 * Reads past the end give zeros, so a record that is cut short is still a sample. */
#ifndef ARMPOSE_FUZZ_ESTIMATOR_INPUT_H
#define ARMPOSE_FUZZ_ESTIMATOR_INPUT_H

#include <stdbool.h>
#include <stdint.h>

#include "armpose/estimator_types.h"
#include "fuzz_target.h"

/* Samples per input at most: every estimator step costs, and libFuzzer wants fast inputs.
 * 20 ms of settling and 0.1 s steps still reach every state well within it. */
#define FUZZ_ESTIMATOR_STEPS_MAX 512u

typedef struct {
    fuzz_input_t in;
    estimator_config_t config;
    estimator_sample_t base;    /* the resting arm, with the changes that stay */
    estimator_sample_t current; /* the record being repeated */
    uint32_t repeats_left;
    uint32_t steps;
    uint32_t jitter; /* state of the dt jitter */
    uint8_t dt_class;
} fuzz_estimator_input_t;

/* Decodes the header: *source ready for fuzz_estimator_next. */
void fuzz_estimator_begin(fuzz_estimator_input_t *source, const uint8_t *data, size_t size);
/* The next sample; false when the input or the step budget is used up. */
bool fuzz_estimator_next(fuzz_estimator_input_t *source, estimator_sample_t *sample);

/* Which documented rule a sample breaks, judged in double with a margin of 1e-4 relative
 * so that a value at the edge may go either way: the sample must then be rejected.
 * started: the estimator had started before this sample (dt is checked from then on). */
bool fuzz_estimator_must_reject(const estimator_config_t *config, const estimator_sample_t *sample,
                                bool started);

/* What a step did, for the checks both arithmetics share. */
typedef struct {
    uint32_t index;      /* from 0, for the messages */
    bool started_before; /* estimator_started before the update */
    bool started_after;
    bool must_reject;        /* the sample breaks a rule of this arithmetic */
    uint32_t flags;          /* the output's */
    uint32_t previous_flags; /* the previous output's (INITIALISING before the first) */
} fuzz_estimator_step_t;

/* The status word's invariants (see the targets' top comments): documented bits only,
 * exactly one state bit, a rejection where one is due that keeps the state bit and neither
 * starts nor restarts, and for an accepted sample the flags its input implies. */
void fuzz_estimator_check_flags(const estimator_config_t *config, const estimator_sample_t *sample,
                                const fuzz_estimator_step_t *step);

/* One line on stderr: the step and every value of its sample, exactly (%a). */
void fuzz_estimator_trace(uint32_t step, const estimator_sample_t *sample);

/* | |q| - 1 | in double. */
double fuzz_quat_norm_error(double w, double x, double y, double z);

#endif
