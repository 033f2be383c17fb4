/* Fuzz target: the estimator (estimator.h) on sample sequences of fuzz_estimator_input.h:
 * the values of a resting arm perturbed or replaced by NaN, infinities, subnormals, huge
 * values; dt of every class; hand quaternions of any norm; any sensor_flags bit.
 *
 * Checked after every step, whatever the input:
 *   - the returned flags are output.flags, and no bit outside the documented status word;
 *   - exactly one of INITIALISING and TRACKING;
 *   - every output value finite; qs, qe, qw unit within 1e-4: the filter's quaternion is
 *     normalised at every step and the posture's products round in float, within 4e-7 of
 *     unit over the whole corpus; a step that leaves the norm to the gyro update's linear
 *     correction is off by 1e-4 to 1e-2 (crashes/estimator_float/gyro-only-*);
 *   - INPUT_REJECTED: the posture (qs, qe, qw, theta) and gyro bias are the previous
 *     output's bit for bit, the state bit is the previous one's (before any output:
 *     INITIALISING with the identity posture), the estimator neither starts nor restarts;
 *   - a sample that breaks a documented rule (fuzz_estimator_must_reject) is rejected;
 *   - an accepted sample's flags follow its input: ACCEL_SATURATED and GYRO_SATURATED
 *     passed on, an unusable gyro axis gives GYRO_SATURATED, POSE_STALE gives POSE_STALE and
 *     GYRO_ONLY (and only it gives POSE_STALE), a saturated accelerometer holds the gate,
 *     RESTARTED only once started, TRACKING only when started, and a sample that does not
 *     start the estimator is an INITIALISING, GYRO_ONLY wait;
 * then the whole sequence again on an estimator whose memory was filled with another
 * pattern before estimator_init must give the same outputs bit for bit (a read of state
 * that init and the steps never wrote would show here; ASan does not see those).
 *
 * Set FUZZ_TRACE in the environment to print every step's sample and flags on stderr (the
 * step at which a sanitizer stops a replay is then the last one printed). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "armpose/estimator.h"
#include "fuzz_estimator_input.h"
#include "fuzz_target.h"

#define UNIT_TOLERANCE 1e-4

/* Per step of the first pass, compared on the second. */
static uint64_t trail[FUZZ_ESTIMATOR_STEPS_MAX];
static uint32_t at_step;
static bool trace;

#define CHECK(cond) FUZZ_CHECK_STEP(cond, at_step)

static bool finite_quat(quat_t q)
{
    return isfinite(q.w) && isfinite(q.x) && isfinite(q.y) && isfinite(q.z);
}

static double norm_error(quat_t q)
{
    return fuzz_quat_norm_error((double)q.w, (double)q.x, (double)q.y, (double)q.z);
}

static bool unit(quat_t q)
{
    return norm_error(q) <= UNIT_TOLERANCE;
}

/* The part of an output that a rejected sample repeats. */
static bool same_posture(const estimator_output_t *a, const estimator_output_t *b)
{
    return memcmp(&a->qs, &b->qs, sizeof a->qs) == 0 && memcmp(&a->qe, &b->qe, sizeof a->qe) == 0 &&
           memcmp(&a->qw, &b->qw, sizeof a->qw) == 0 &&
           memcmp(a->theta_rad, b->theta_rad, sizeof a->theta_rad) == 0 &&
           memcmp(&a->gyro_bias_radps, &b->gyro_bias_radps, sizeof a->gyro_bias_radps) == 0;
}

static uint64_t fnv1a(const void *data, size_t size)
{
    const uint8_t *p = data;
    uint64_t h = 0xcbf29ce484222325u;
    for (size_t i = 0; i < size; i++) {
        h = (h ^ p[i]) * 0x100000001b3u;
    }
    return h;
}

static void check_step(const fuzz_estimator_input_t *source, const estimator_sample_t *s,
                       bool started_before, bool started_after, uint32_t returned,
                       const estimator_output_t *out, const estimator_output_t *previous)
{
    const estimator_config_t *c = &source->config;
    const uint32_t f = out->flags;
    CHECK(returned == f);
    CHECK(finite_quat(out->qs) && finite_quat(out->qe) && finite_quat(out->qw));
    for (int i = 0; i < 7; i++) {
        CHECK(isfinite(out->theta_rad[i]));
    }
    CHECK(isfinite(out->gyro_bias_radps.x) && isfinite(out->gyro_bias_radps.y) &&
          isfinite(out->gyro_bias_radps.z));
    CHECK(unit(out->qs));
    CHECK(unit(out->qe));
    CHECK(unit(out->qw));

    const fuzz_estimator_step_t step = {
        .index = at_step,
        .started_before = started_before,
        .started_after = started_after,
        .must_reject = fuzz_estimator_must_reject(c, s, started_before),
        .flags = f,
        .previous_flags = previous->flags,
    };
    fuzz_estimator_check_flags(c, s, &step);
    if (f & ESTIMATOR_FLAG_INPUT_REJECTED) {
        CHECK(same_posture(out, previous));
    }
}

static estimator_t estimator;

static void run(const uint8_t *data, size_t size, bool record)
{
    fuzz_estimator_input_t source;
    fuzz_estimator_begin(&source, data, size);
    memset(&estimator, record ? 0x00 : 0xa5, sizeof estimator);
    FUZZ_CHECK(estimator_init(&estimator, &source.config) == ESTIMATOR_OK);

    /* What the estimator shows before its first output. */
    estimator_output_t previous;
    memset(&previous, 0, sizeof previous);
    previous.qs = previous.qe = previous.qw = QUAT_IDENTITY;
    previous.flags = ESTIMATOR_FLAG_INITIALISING;

    estimator_sample_t sample;
    for (at_step = 0; fuzz_estimator_next(&source, &sample); at_step++) {
        if (trace && record) {
            fuzz_estimator_trace(at_step, &sample);
        }
        bool started_before = estimator_started(&estimator);
        estimator_output_t out;
        memset(&out, 0x5a, sizeof out);
        uint32_t returned = estimator_update(&estimator, &sample, &out);
        if (trace && record) {
            fprintf(stderr,
                    "step %lu: -> flags 0x%03lx qs %.8f %.8f %.8f %.8f "
                    "|qs|-1 %.3g |qe|-1 %.3g |qw|-1 %.3g\n",
                    (unsigned long)at_step, (unsigned long)returned, (double)out.qs.w,
                    (double)out.qs.x, (double)out.qs.y, (double)out.qs.z, norm_error(out.qs),
                    norm_error(out.qe), norm_error(out.qw));
        }
        check_step(&source, &sample, started_before, estimator_started(&estimator), returned, &out,
                   &previous);
        uint64_t h = fnv1a(&out, sizeof out);
        if (record) {
            trail[at_step] = h;
        } else {
            CHECK(trail[at_step] == h);
        }
        previous = out;
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static bool once;
    if (!once) {
        once = true;
        trace = getenv("FUZZ_TRACE") != NULL;
    }
    run(data, size, true);
    run(data, size, false);
    return 0;
}
