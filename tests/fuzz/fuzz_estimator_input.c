/* The estimator targets' input decoding: see fuzz_estimator_input.h. */
#include "fuzz_estimator_input.h"

#include <float.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "armpose/fixed/fixed_estimator.h"
#include "armpose/quaternion.h"
#include "resting_arm.h"

#define DEG RESTING_DEG

/* The postures a sequence starts from: the tests' resting arm, then three that sit near
 * the branch points the output has to handle (theta2 and theta6 near 0, elbow stretched). */
static const float postures[4][7] = {
    {20.0f * DEG, 45.0f * DEG, 10.0f * DEG, 5.0f * DEG, 10.0f * DEG, 40.0f * DEG, -10.0f * DEG},
    {20.0f * DEG, 0.5f * DEG, 10.0f * DEG, 5.0f * DEG, 10.0f * DEG, 40.0f * DEG, -10.0f * DEG},
    {-30.0f * DEG, 80.0f * DEG, 60.0f * DEG, 85.0f * DEG, 0.0f, 90.0f * DEG, 0.0f},
    {20.0f * DEG, 45.0f * DEG, 10.0f * DEG, 30.0f * DEG, 10.0f * DEG, 0.3f * DEG, -10.0f * DEG},
};

/* A default configuration and valid perturbations of it, each away from every limit of
 * the configuration checks, so that both arithmetics take all of them. */
static void configure(uint8_t header, estimator_config_t *c)
{
    estimator_config_default(c);
    switch (header & 7u) {
        case 0:
            break;
        case 1:
            c->gate_enabled = false;
            break;
        case 2: /* the paper's eq 39: a fixed attitude noise instead of the fit's own */
            c->attitude_noise_from_fit = false;
            break;
        case 3: /* no output filters to invert */
            c->accel_filter_hz = 0.0f;
            c->gyro_filter_hz = 0.0f;
            break;
        case 4: /* another patient and board */
            c->upper_arm_m = 0.33f;
            c->forearm_m = 0.29f;
            c->accel_a_m = (vec3_t){0.0f, 0.0f, -0.08f};
            c->accel_b_m = (vec3_t){0.0f, 0.0f, -0.25f};
            break;
        case 5:
            c->handle_offset = quat_normalise((quat_t){0.9f, 0.1f, -0.3f, 0.2f});
            break;
        case 6: /* longer gaps, a longer hold-off */
            c->max_gap_s = 0.5f;
            c->gate_holdoff_s = 0.2f;
            break;
        default: /* more iterations, more damping */
            c->gn_iterations = 3u;
            c->gn_initial_iterations = 8u;
            c->gn_damping = 1e-3f;
            break;
    }
    if (header & 8u) {
        c->settle_time_s = 0.02f;
    }
}

void fuzz_estimator_begin(fuzz_estimator_input_t *source, const uint8_t *data, size_t size)
{
    memset(source, 0, sizeof *source);
    source->in = (fuzz_input_t){data, size, 0};
    uint8_t header = fuzz_u8(&source->in);
    configure(header, &source->config);
    /* Header bit 6: both points 4 cm off the humeral axis, so that either arithmetic's
     * lever-arm compensation runs. */
    if (header & 0x40u) {
        source->config.accel_a_m.x = 0.04f;
        source->config.accel_b_m.x = 0.04f;
    }
    const float *theta = postures[(header >> 4) & 3u];
    if (header & 0x80u) {
        source->config.mount = resting_mount;
        source->config.shoulder_m = resting_shoulder;
        source->base = resting_sample_mounted(theta, resting_mount, resting_shoulder);
    } else {
        source->base = resting_sample(theta);
    }
    source->jitter = 0x9e3779b9u;
}

static float bits_to_float(uint32_t bits)
{
    float value;
    memcpy(&value, &bits, sizeof value);
    return value;
}

/* A signed byte, -128..127, without an implementation-defined conversion. */
static float signed_byte(uint8_t b)
{
    return (float)((int)b - 128);
}

/* The value of a change: what the field becomes, from its current value. */
static float changed_value(fuzz_input_t *in, uint8_t how, float value)
{
    float sign = (how & 0x10u) ? -1.0f : 1.0f;
    switch (how & 0x0fu) {
        case 0:
            return NAN;
        case 1:
            return INFINITY;
        case 2:
            return -INFINITY;
        case 3:
            return FLT_MIN * 0x1p-10f * (float)(1u + (how >> 4));
        case 4:
            return -FLT_MIN * 0x1p-3f / (float)(1u + (how >> 4));
        case 5:
            return 0.0f;
        case 6:
            return -0.0f;
        case 7:
            return sign * 1e18f;
        case 8:
            return sign * FLT_MAX;
        case 9:
            return sign * 1e-30f;
        case 10:
            return bits_to_float(fuzz_u32(in));
        case 11:
            return value + signed_byte(fuzz_u8(in)) * 1e-4f;
        case 12:
            return value + signed_byte(fuzz_u8(in)) * 1e-2f;
        case 13:
            return value + signed_byte(fuzz_u8(in));
        case 14:
            return value * ldexpf(1.0f, (int)(how >> 4) - 8);
        default:
            return (float)((int)(how >> 4) - 8) * 0.25f;
    }
}

static float *field(estimator_sample_t *s, unsigned index)
{
    float *fields[16] = {
        &s->gyro_radps.x,   &s->gyro_radps.y,   &s->gyro_radps.z,   &s->accel_a_mps2.x,
        &s->accel_a_mps2.y, &s->accel_a_mps2.z, &s->accel_b_mps2.x, &s->accel_b_mps2.y,
        &s->accel_b_mps2.z, &s->wrist_m.x,      &s->wrist_m.y,      &s->wrist_m.z,
        &s->hand.w,         &s->hand.x,         &s->hand.y,         &s->hand.z,
    };
    return fields[index % 16u];
}

static vec3_t scaled(vec3_t v, float f)
{
    return (vec3_t){v.x * f, v.y * f, v.z * f};
}

static void apply_change(estimator_sample_t *s, unsigned target, uint8_t how, fuzz_input_t *in)
{
    if (target >= 16u && target < 20u) {
        float f = changed_value(in, how, 1.0f);
        switch (target) {
            case 16:
                s->hand = (quat_t){s->hand.w * f, s->hand.x * f, s->hand.y * f, s->hand.z * f};
                break;
            case 17:
                s->wrist_m = scaled(s->wrist_m, f);
                break;
            case 18:
                s->accel_a_mps2 = scaled(s->accel_a_mps2, f);
                s->accel_b_mps2 = scaled(s->accel_b_mps2, f);
                break;
            default:
                s->gyro_radps = scaled(s->gyro_radps, f);
                break;
        }
        return;
    }
    float *value = field(s, target >= 20u ? target - 20u : target);
    *value = changed_value(in, how, *value);
}

static float dt_of(fuzz_estimator_input_t *source)
{
    const float max_gap = source->config.max_gap_s;
    switch (source->dt_class) {
        case 0:
            return 0.0f;
        case 1:
            return 1e-10f;
        case 2:
            return FLT_MIN * 0x1p-4f;
        case 3:
            return -1e-3f;
        case 4:
            return NAN;
        case 5:
            return INFINITY;
        case 6:
            return -INFINITY;
        case 7:
        case 8:
            return 1e-3f;
        case 9: /* an xorshift step: a different period for every repeat */
            source->jitter ^= source->jitter << 13;
            source->jitter ^= source->jitter >> 17;
            source->jitter ^= source->jitter << 5;
            return 1e-3f * (0.5f + (float)(source->jitter >> 24) / 256.0f);
        case 10:
            return max_gap * 0.99f;
        case 11:
            return max_gap * 2.5f;
        case 12:
            return 5e-5f;
        case 13:
            return 1e-4f;
        default:
            return 1e30f;
    }
}

bool fuzz_estimator_next(fuzz_estimator_input_t *source, estimator_sample_t *sample)
{
    if (source->steps >= FUZZ_ESTIMATOR_STEPS_MAX) {
        return false;
    }
    if (source->repeats_left == 0u) {
        fuzz_input_t *in = &source->in;
        if (!fuzz_more(in)) {
            return false;
        }
        uint8_t control = fuzz_u8(in);
        uint8_t flags = fuzz_u8(in);
        source->repeats_left = (control & 0x80u) ? 1u + fuzz_u8(in) : 1u;
        uint32_t word = 0;
        if (flags & 0x01u) {
            word |= ESTIMATOR_FLAG_ACCEL_SATURATED;
        }
        if (flags & 0x02u) {
            word |= ESTIMATOR_FLAG_GYRO_SATURATED;
        }
        if (flags & 0x04u) {
            word |= ESTIMATOR_INPUT_GYRO_X_UNUSABLE;
        }
        if (flags & 0x08u) {
            word |= ESTIMATOR_INPUT_GYRO_Y_UNUSABLE;
        }
        if (flags & 0x10u) {
            word |= ESTIMATOR_INPUT_GYRO_Z_UNUSABLE;
        }
        if (flags & 0x20u) {
            word |= ESTIMATOR_INPUT_POSE_STALE;
        }
        if (flags & 0x40u) {
            word |= FX_ESTIMATOR_INPUT_UNREPRESENTABLE;
        }
        if (flags & 0x80u) {
            word ^= fuzz_u32(in);
        }
        source->dt_class = control & 0x0fu;
        estimator_sample_t s = source->base;
        s.dt_s = source->dt_class == 15u ? bits_to_float(fuzz_u32(in)) : dt_of(source);
        s.sensor_flags = word;
        unsigned changes = (control >> 4) & 7u;
        for (unsigned i = 0; i < changes; i++) {
            uint8_t target = fuzz_u8(in);
            uint8_t how = fuzz_u8(in);
            fuzz_input_t replay = *in;
            apply_change(&s, target & 0x1fu, how, in);
            if (target & 0x80u) {
                /* The same argument bytes again, for the sample that stays. */
                apply_change(&source->base, target & 0x1fu, how, &replay);
            }
        }
        source->current = s;
    } else if (source->dt_class == 9u) {
        source->current.dt_s = dt_of(source);
    }
    source->repeats_left--;
    source->steps++;
    *sample = source->current;
    return true;
}

static double norm3(vec3_t v)
{
    double x = (double)v.x, y = (double)v.y, z = (double)v.z;
    return sqrt(x * x + y * y + z * z);
}

static bool finite3(vec3_t v)
{
    return isfinite(v.x) && isfinite(v.y) && isfinite(v.z);
}

double fuzz_quat_norm_error(double w, double x, double y, double z)
{
    return fabs(sqrt(w * w + x * x + y * y + z * z) - 1.0);
}

bool fuzz_estimator_must_reject(const estimator_config_t *c, const estimator_sample_t *s,
                                bool started)
{
    const double margin = 1e-4;
    const quat_t q = s->hand;
    if (!finite3(s->gyro_radps) || !finite3(s->accel_a_mps2) || !finite3(s->accel_b_mps2) ||
        !finite3(s->wrist_m) || !isfinite(q.w) || !isfinite(q.x) || !isfinite(q.y) ||
        !isfinite(q.z)) {
        return true;
    }
    if (started && !(s->dt_s > 0.0f && isfinite(s->dt_s))) {
        return true;
    }
    double max_accel = (double)c->max_accel_mps2 * (1.0 + margin);
    return norm3(s->accel_a_mps2) > max_accel || norm3(s->accel_b_mps2) > max_accel ||
           norm3(s->gyro_radps) > (double)c->max_rate_radps * (1.0 + margin) ||
           fuzz_quat_norm_error((double)q.w, (double)q.x, (double)q.y, (double)q.z) >
               (double)c->hand_norm_tolerance + margin ||
           norm3(vec3_sub(s->wrist_m, c->shoulder_m)) <
               (double)c->min_wrist_distance_m * (1.0 - margin);
}

void fuzz_estimator_trace(uint32_t step, const estimator_sample_t *s)
{
    fprintf(stderr,
            "step %lu: dt %a gyro %a %a %a accel A %a %a %a B %a %a %a wrist %a %a %a "
            "hand %a %a %a %a sensor_flags 0x%08lx\n",
            (unsigned long)step, (double)s->dt_s, (double)s->gyro_radps.x, (double)s->gyro_radps.y,
            (double)s->gyro_radps.z, (double)s->accel_a_mps2.x, (double)s->accel_a_mps2.y,
            (double)s->accel_a_mps2.z, (double)s->accel_b_mps2.x, (double)s->accel_b_mps2.y,
            (double)s->accel_b_mps2.z, (double)s->wrist_m.x, (double)s->wrist_m.y,
            (double)s->wrist_m.z, (double)s->hand.w, (double)s->hand.x, (double)s->hand.y,
            (double)s->hand.z, (unsigned long)s->sensor_flags);
}

/* Bits 0-11 of the status word (estimator_types.h), MODEL_MISMATCH the last. */
#define DOCUMENTED_FLAGS 0xfffu
#define STATE_FLAGS (ESTIMATOR_FLAG_INITIALISING | ESTIMATOR_FLAG_TRACKING)

void fuzz_estimator_check_flags(const estimator_config_t *c, const estimator_sample_t *s,
                                const fuzz_estimator_step_t *step)
{
#define CHECK(cond) FUZZ_CHECK_STEP(cond, step->index)
    const uint32_t f = step->flags;
    CHECK((f & ~DOCUMENTED_FLAGS) == 0u);
    CHECK((f & STATE_FLAGS) == ESTIMATOR_FLAG_INITIALISING ||
          (f & STATE_FLAGS) == ESTIMATOR_FLAG_TRACKING);
    if (step->must_reject) {
        CHECK(f & ESTIMATOR_FLAG_INPUT_REJECTED);
    }
    if (f & ESTIMATOR_FLAG_INPUT_REJECTED) {
        CHECK((f & STATE_FLAGS) == (step->previous_flags & STATE_FLAGS));
        CHECK(step->started_after == step->started_before);
        CHECK(!(f & ESTIMATOR_FLAG_RESTARTED));
        return;
    }
    const uint32_t in = s->sensor_flags;
    const uint32_t unusable = ESTIMATOR_INPUT_GYRO_X_UNUSABLE | ESTIMATOR_INPUT_GYRO_Y_UNUSABLE |
                              ESTIMATOR_INPUT_GYRO_Z_UNUSABLE;
    if (in & ESTIMATOR_FLAG_ACCEL_SATURATED) {
        CHECK(f & ESTIMATOR_FLAG_ACCEL_SATURATED);
    }
    if (in & (ESTIMATOR_FLAG_GYRO_SATURATED | unusable)) {
        CHECK(f & ESTIMATOR_FLAG_GYRO_SATURATED);
    }
    CHECK(!(f & ESTIMATOR_FLAG_POSE_STALE) == !(in & ESTIMATOR_INPUT_POSE_STALE));
    if (in & ESTIMATOR_INPUT_POSE_STALE) {
        CHECK(f & ESTIMATOR_FLAG_GYRO_ONLY);
    }
    if (c->gate_enabled && (f & ESTIMATOR_FLAG_ACCEL_SATURATED)) {
        CHECK(f & ESTIMATOR_FLAG_GYRO_ONLY);
    }
    if (f & ESTIMATOR_FLAG_RESTARTED) {
        CHECK(step->started_before);
    }
    if (f & ESTIMATOR_FLAG_TRACKING) {
        CHECK(step->started_after);
    }
    if (!step->started_after) {
        CHECK((f & ESTIMATOR_FLAG_INITIALISING) && (f & ESTIMATOR_FLAG_GYRO_ONLY));
    }
#undef CHECK
}
