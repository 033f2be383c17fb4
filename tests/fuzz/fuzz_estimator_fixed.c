/* Fuzz target: the fixed-point estimator (fixed/fixed_estimator.h), fed through its float
 * boundary (fx_estimator_sample_from_float) with the sample sequences of
 * fuzz_estimator_input.h, the same bytes as fuzz_estimator_float.c's.
 *
 * Checked after every step, on the Q-format output itself:
 *   - the returned flags are output.flags, and no bit outside the documented status word;
 *   - exactly one of INITIALISING and TRACKING;
 *   - qs, qe, qw unit within UNIT_TOLERANCE (below), the joint angles within
 *     FX_POSTURE_ANGLE_LIMIT, the output's float conversion (fx_estimator_output_to_float)
 *     finite;
 *   - INPUT_REJECTED: the posture (qs, qe, qw, theta) and gyro bias are the previous
 *     output's bit for bit, the state bit is the previous one's (before any output:
 *     INITIALISING with the identity posture), the estimator neither starts nor restarts;
 *   - a sample that breaks a documented rule is rejected: those of the float build
 *     (fuzz_estimator_must_reject) and, here, a value outside its Q format or any sample
 *     carrying FX_ESTIMATOR_INPUT_UNREPRESENTABLE;
 *   - an accepted sample's flags follow its input as in fuzz_estimator_float.c;
 * then the whole sequence again on an estimator whose memory was filled with another
 * pattern before fx_estimator_init must give the same outputs bit for bit.
 *
 * Set FUZZ_TRACE in the environment to print every step's sample and flags on stderr (the
 * step at which a sanitizer stops a replay is then the last one printed). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "armpose/fixed/fixed_estimator.h"
#include "fuzz_estimator_input.h"
#include "fuzz_target.h"

/* What Q1.30 allows: it resolves 9.3e-10, fx_quat_normalise is within 4e-9 of unit and a
 * product within 2.5e-9 per component (firmware/fixed/README.md), and the outputs are a
 * normalised filter quaternion and at most three products of it: about 1.2e-8 at worst, 3.7e-9 seen
 * over the whole corpus. 1e-7 leaves room for the rounding and none for a lost
 * normalisation (1e-4 and more, crashes/estimator_fixed/gyro-only-*) or a clamped
 * component. */
#define UNIT_TOLERANCE 1e-7

static uint64_t trail[FUZZ_ESTIMATOR_STEPS_MAX];
static uint32_t at_step;
static bool trace;

#define CHECK(cond) FUZZ_CHECK_STEP(cond, at_step)

static bool unit(fx_quat_t q)
{
    const double s = ldexp(1.0, -FX_UNIT_FRAC);
    return fuzz_quat_norm_error(q.w * s, q.x * s, q.y * s, q.z * s) <= UNIT_TOLERANCE;
}

static bool same_posture(const fx_estimator_output_t *a, const fx_estimator_output_t *b)
{
    return memcmp(&a->qs, &b->qs, sizeof a->qs) == 0 && memcmp(&a->qe, &b->qe, sizeof a->qe) == 0 &&
           memcmp(&a->qw, &b->qw, sizeof a->qw) == 0 &&
           memcmp(a->theta, b->theta, sizeof a->theta) == 0 &&
           memcmp(&a->gyro_bias, &b->gyro_bias, sizeof a->gyro_bias) == 0;
}

/* Whether v (finite) is beyond what frac fractional bits in an int32 hold, with the margin
 * that leaves the rounding at the edge either way. */
static bool beyond_format(float v, int frac)
{
    return fabs((double)v) > ldexp(1.0, 31 - frac) * (1.0 + 1e-6);
}

static bool vec_beyond(vec3_t v, int frac)
{
    return beyond_format(v.x, frac) || beyond_format(v.y, frac) || beyond_format(v.z, frac);
}

static bool unrepresentable(const estimator_sample_t *s)
{
    /* A finite dt of 2 s or more is clamped rather than refused (fixed_estimator.h). */
    bool dt = isfinite(s->dt_s) && s->dt_s < 2.0f && beyond_format(s->dt_s, FX_TIME_FRAC);
    return dt || vec_beyond(s->gyro_radps, FX_RATE_FRAC) ||
           vec_beyond(s->accel_a_mps2, FX_ACCEL_FRAC) ||
           vec_beyond(s->accel_b_mps2, FX_ACCEL_FRAC) || vec_beyond(s->wrist_m, FX_LENGTH_FRAC) ||
           beyond_format(s->hand.w, FX_UNIT_FRAC) || beyond_format(s->hand.x, FX_UNIT_FRAC) ||
           beyond_format(s->hand.y, FX_UNIT_FRAC) || beyond_format(s->hand.z, FX_UNIT_FRAC);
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
                       const fx_estimator_output_t *out, const fx_estimator_output_t *previous)
{
    const estimator_config_t *c = &source->config;
    const uint32_t f = out->flags;
    CHECK(returned == f);
    CHECK(unit(out->qs));
    CHECK(unit(out->qe));
    CHECK(unit(out->qw));
    for (int i = 0; i < 7; i++) {
        CHECK(out->theta[i] <= FX_POSTURE_ANGLE_LIMIT && out->theta[i] >= -FX_POSTURE_ANGLE_LIMIT);
    }
    estimator_output_t as_float;
    fx_estimator_output_to_float(out, &as_float);
    CHECK(as_float.flags == f);
    for (int i = 0; i < 7; i++) {
        CHECK(isfinite(as_float.theta_rad[i]));
    }

    const bool must_reject = fuzz_estimator_must_reject(c, s, started_before) ||
                             unrepresentable(s) ||
                             (s->sensor_flags & FX_ESTIMATOR_INPUT_UNREPRESENTABLE) != 0u;
    const fuzz_estimator_step_t step = {
        .index = at_step,
        .started_before = started_before,
        .started_after = started_after,
        .must_reject = must_reject,
        .flags = f,
        .previous_flags = previous->flags,
    };
    fuzz_estimator_check_flags(c, s, &step);
    if (f & ESTIMATOR_FLAG_INPUT_REJECTED) {
        CHECK(same_posture(out, previous));
    }
}

static fx_estimator_t estimator;

static void run(const uint8_t *data, size_t size, bool record)
{
    fuzz_estimator_input_t source;
    fuzz_estimator_begin(&source, data, size);
    memset(&estimator, record ? 0x00 : 0xa5, sizeof estimator);
    FUZZ_CHECK(fx_estimator_init(&estimator, &source.config) == ESTIMATOR_OK);

    fx_estimator_output_t previous;
    memset(&previous, 0, sizeof previous);
    previous.qs = previous.qe = previous.qw = (fx_quat_t){FX_ONE_UNIT, 0, 0, 0};
    previous.flags = ESTIMATOR_FLAG_INITIALISING;

    estimator_sample_t sample;
    for (at_step = 0; fuzz_estimator_next(&source, &sample); at_step++) {
        fx_estimator_sample_t q;
        fx_estimator_sample_from_float(&sample, &q);
        if (trace && record) {
            fuzz_estimator_trace(at_step, &sample);
        }
        bool started_before = estimator.started;
        fx_estimator_output_t out;
        memset(&out, 0x5a, sizeof out);
        uint32_t returned = fx_estimator_update(&estimator, &q, &out);
        if (trace && record) {
            const double u = ldexp(1.0, -FX_UNIT_FRAC);
            fprintf(stderr,
                    "step %lu: -> flags 0x%03lx qs %.10f %.10f %.10f %.10f "
                    "|qs|-1 %.3g |qe|-1 %.3g |qw|-1 %.3g\n",
                    (unsigned long)at_step, (unsigned long)returned, out.qs.w * u, out.qs.x * u,
                    out.qs.y * u, out.qs.z * u,
                    fuzz_quat_norm_error(out.qs.w * u, out.qs.x * u, out.qs.y * u, out.qs.z * u),
                    fuzz_quat_norm_error(out.qe.w * u, out.qe.x * u, out.qe.y * u, out.qe.z * u),
                    fuzz_quat_norm_error(out.qw.w * u, out.qw.x * u, out.qw.y * u, out.qw.z * u));
        }
        check_step(&source, &sample, started_before, estimator.started, returned, &out, &previous);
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
