#include "armpose/sensor_frontend.h"

#include <math.h>
#include <stddef.h>

#define DEG_TO_RAD 0.01745329251994329577f
#define MAX_CODE (SENSOR_FRONTEND_ADC_CODES - 1u)
/* Anything a count may decode to stays below this, so no arithmetic downstream overflows. */
#define DECODE_BOUND 1e6f
/* Zero codes beyond this lose their fraction in float and overflow the integer split. */
#define ZERO_CODE_BOUND 4194304.0f
#define ACCEL_CHANNELS 8u
#define AXIS_X 0u
#define AXIS_Y 1u
#define AXIS_Z 2u
#define AXIS_X2 3u

static const sensor_accel_calibration_t identity_accel = {
    .offset_mps2 = {0.0f, 0.0f, 0.0f, 0.0f},
    .scale = {1.0f, 1.0f, 1.0f, 1.0f},
    .alignment = {{1.0f, 0.0f, 0.0f}, {0.0f, 1.0f, 0.0f}, {0.0f, 0.0f, 1.0f}},
};

static const sensor_gyro_calibration_t identity_gyro = {
    .offset_radps = {0.0f, 0.0f, 0.0f},
    .scale = {1.0f, 1.0f, 1.0f},
    .alignment = {{1.0f, 0.0f, 0.0f}, {0.0f, 1.0f, 0.0f}, {0.0f, 0.0f, 1.0f}},
};

void sensor_frontend_config_default(sensor_frontend_config_t *config)
{
    *config = (sensor_frontend_config_t){
        .channel_map = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13},
        .oversample = 4,
        .adc_vref_v = 3.3f,
        .accel_divider = 2.0f / 3.0f,
        .gyro_divider = 2.0f / 3.0f,
        /* ADXL203 at 5 V: zero g at Vs/2, Vs/5 per g. */
        .accel_zero_v = 2.5f,
        .accel_v_per_g = 1.0f,
        .accel_range_g = 1.7f,
        .gravity_mps2 = 9.81f,
        .gyro_ref_v = 2.5f,
        .gyro_v_per_dps = 12.5e-3f,
        .gyro_range_dps = 150.0f,
        .gyro_ref_tolerance = 0.10f,
        .saturation_fraction = 0.97f,
        /* The dividers keep every sensor output 500+ codes from either rail, so a generous
         * margin costs nothing and still catches a rail seen through noise. */
        .rail_margin_codes = 32,
        .rail_window_samples = 50,
        .constant_window_samples = 50,
        .accel_a = identity_accel,
        .accel_b = identity_accel,
        .gyro = identity_gyro,
    };
}

const char *sensor_frontend_error_string(sensor_frontend_error_t error)
{
    switch (error) {
        case SENSOR_FRONTEND_OK:
            return "ok";
        case SENSOR_FRONTEND_ERROR_NULL:
            return "null argument";
        case SENSOR_FRONTEND_ERROR_NOT_FINITE:
            return "a configuration value is not finite";
        case SENSOR_FRONTEND_ERROR_OVERSAMPLE:
            return "oversample must be 1..64";
        case SENSOR_FRONTEND_ERROR_CHANNEL_MAP:
            return "the channel map must be a permutation of 0..13";
        case SENSOR_FRONTEND_ERROR_SENSOR:
            return "invalid ADC or sensor model: values must be positive, the REF tolerance in "
                   "(0, 1), the accelerometer zero and the REF window inside the ADC span";
        case SENSOR_FRONTEND_ERROR_CALIBRATION:
            return "invalid calibration: scales nonzero, offsets within the range, alignment "
                   "not singular";
        case SENSOR_FRONTEND_ERROR_DETECTION:
            return "invalid detection: saturation fraction in (0, 1], rail margin below 2048 "
                   "codes, windows 1..65535 samples";
        case SENSOR_FRONTEND_ERROR_DECODE_RANGE:
            return "some count would decode beyond +-1e6 SI units";
    }
    return "unknown error";
}

static bool all_finite(const float *values, size_t count)
{
    for (size_t i = 0; i < count; i++) {
        if (!isfinite(values[i])) {
            return false;
        }
    }
    return true;
}

static bool floats_finite(const sensor_frontend_config_t *c)
{
    const float model[] = {
        c->adc_vref_v,     c->accel_divider,  c->gyro_divider,       c->accel_zero_v,
        c->accel_v_per_g,  c->accel_range_g,  c->gravity_mps2,       c->gyro_ref_v,
        c->gyro_v_per_dps, c->gyro_range_dps, c->gyro_ref_tolerance, c->saturation_fraction,
    };
    const sensor_accel_calibration_t *points[2] = {&c->accel_a, &c->accel_b};
    for (size_t p = 0; p < 2; p++) {
        if (!all_finite(points[p]->offset_mps2, 4) || !all_finite(points[p]->scale, 4) ||
            !all_finite(&points[p]->alignment[0][0], 9)) {
            return false;
        }
    }
    return all_finite(model, sizeof model / sizeof model[0]) &&
           all_finite(c->gyro.offset_radps, 3) && all_finite(c->gyro.scale, 3) &&
           all_finite(&c->gyro.alignment[0][0], 9);
}

static bool channel_map_valid(const uint8_t map[SENSOR_CHANNEL_COUNT])
{
    uint32_t seen = 0;
    for (size_t c = 0; c < SENSOR_CHANNEL_COUNT; c++) {
        if (map[c] >= SENSOR_CHANNEL_COUNT || (seen & (1u << map[c])) != 0) {
            return false;
        }
        seen |= 1u << map[c];
    }
    return true;
}

/* Nearly dependent rows would make two output axes read one sensor direction: the volume
 * the rows span must be at least 1e-3 of the box their lengths allow (Hadamard's bound). */
static bool alignment_regular(const float (*alignment)[3][3])
{
    const float(*m)[3] = *alignment;
    float det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
                m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
                m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    float box = 1.0f;
    for (size_t i = 0; i < 3; i++) {
        box *= sqrtf(m[i][0] * m[i][0] + m[i][1] * m[i][1] + m[i][2] * m[i][2]);
    }
    return fabsf(det) > 1e-3f * box;
}

static bool calibration_valid(const float *offset, const float *scale, size_t count, float range,
                              const float (*alignment)[3][3])
{
    for (size_t i = 0; i < count; i++) {
        if (!(scale[i] != 0.0f) || !(fabsf(offset[i]) <= range)) {
            return false;
        }
    }
    return alignment_regular(alignment);
}

/* Largest |row . v| over |v_j| <= bound. */
static float alignment_gain(const float (*alignment)[3][3])
{
    const float(*m)[3] = *alignment;
    float gain = 0.0f;
    for (size_t i = 0; i < 3; i++) {
        gain = fmaxf(gain, fabsf(m[i][0]) + fabsf(m[i][1]) + fabsf(m[i][2]));
    }
    return gain;
}

/* Everything derived from a configuration, computed once for validation and for init. */
typedef struct {
    int32_t accel_zero_int[8];
    float accel_zero_frac[8];
    float accel_gain[8];
    float gyro_gain[3];
    float gyro_bias[3];
    uint32_t max_sum;
    uint32_t rail_low_sum;  /* highest sum at the low rail */
    uint32_t rail_high_sum; /* lowest sum at the high rail */
    uint32_t ref_low_sum;
    uint32_t ref_high_sum;
} derived_t;

static sensor_frontend_error_t derive(const sensor_frontend_config_t *c, derived_t *d)
{
    const float n = (float)c->oversample;
    d->max_sum = c->oversample * MAX_CODE;
    d->rail_low_sum = c->oversample * c->rail_margin_codes;
    d->rail_high_sum = c->oversample * (MAX_CODE - c->rail_margin_codes);

    /* Accelerometers: s = scale g / v_per_g (m k - zero - offset v_per_g / g) with
     * k = vref / 4096 / divider; as a function of the sum, gain (sum - N (q - 1/2)) where q
     * is the code of zero plus offset. */
    const float codes_per_v = (float)SENSOR_FRONTEND_ADC_CODES * c->accel_divider / c->adc_vref_v;
    const float nominal_zero = c->accel_zero_v * codes_per_v;
    if (!(nominal_zero > (float)c->rail_margin_codes) ||
        !(nominal_zero < (float)(MAX_CODE - c->rail_margin_codes))) {
        return SENSOR_FRONTEND_ERROR_SENSOR;
    }
    const sensor_accel_calibration_t *points[2] = {&c->accel_a, &c->accel_b};
    float accel_bound = 0.0f;
    for (size_t ch = 0; ch < ACCEL_CHANNELS; ch++) {
        const sensor_accel_calibration_t *cal = points[ch / 4u];
        size_t axis = ch % 4u;
        float q = (c->accel_zero_v + cal->offset_mps2[axis] * c->accel_v_per_g / c->gravity_mps2) *
                  codes_per_v;
        if (!(fabsf(q) < ZERO_CODE_BOUND)) {
            return SENSOR_FRONTEND_ERROR_DECODE_RANGE;
        }
        /* q - floor(q) is exact, so the integer part cancels exactly per sample. */
        float whole = floorf(q);
        d->accel_zero_int[ch] = (int32_t)c->oversample * (int32_t)whole;
        d->accel_zero_frac[ch] = n * (q - whole) - 0.5f * n;
        d->accel_gain[ch] =
            cal->scale[axis] * c->gravity_mps2 / (c->accel_v_per_g * codes_per_v * n);
        float zero = (float)d->accel_zero_int[ch] + d->accel_zero_frac[ch];
        float extreme = fmaxf(fabsf(zero), fabsf((float)d->max_sum - zero));
        accel_bound = fmaxf(accel_bound, fabsf(d->accel_gain[ch]) * extreme);
    }
    if (!(accel_bound *
              fmaxf(alignment_gain(&c->accel_a.alignment), alignment_gain(&c->accel_b.alignment)) <=
          DECODE_BOUND)) {
        return SENSOR_FRONTEND_ERROR_DECODE_RANGE;
    }

    /* REF window in sums, strictly inside the rails: a REF at a rail is never plausible. */
    const float gyro_codes_per_v =
        (float)SENSOR_FRONTEND_ADC_CODES * c->gyro_divider / c->adc_vref_v;
    const float nominal_ref = c->gyro_ref_v * gyro_codes_per_v;
    float ref_low = ceilf(n * (nominal_ref * (1.0f - c->gyro_ref_tolerance) - 0.5f));
    float ref_high = floorf(n * (nominal_ref * (1.0f + c->gyro_ref_tolerance) - 0.5f));
    if (!(nominal_ref > (float)c->rail_margin_codes) ||
        !(nominal_ref < (float)(MAX_CODE - c->rail_margin_codes))) {
        return SENSOR_FRONTEND_ERROR_SENSOR;
    }
    ref_low = fmaxf(ref_low, (float)(d->rail_low_sum + 1u));
    ref_high = fminf(ref_high, (float)(d->rail_high_sum - 1u));
    if (!(ref_low <= ref_high)) {
        return SENSOR_FRONTEND_ERROR_SENSOR;
    }
    d->ref_low_sum = (uint32_t)ref_low;
    d->ref_high_sum = (uint32_t)ref_high;

    /* Gyros: with m = sum / N + 1/2 the ratio m_rate / m_ref - 1 is
     * (sum_rate - sum_ref) / (sum_ref + N / 2), N cancelling. */
    const float rate_scale = c->gyro_ref_v / c->gyro_v_per_dps * DEG_TO_RAD;
    const float min_denominator = (float)d->ref_low_sum + 0.5f * n;
    float gyro_bound = 0.0f;
    for (size_t i = 0; i < 3; i++) {
        d->gyro_gain[i] = c->gyro.scale[i] * rate_scale;
        d->gyro_bias[i] = c->gyro.scale[i] * c->gyro.offset_radps[i];
        float largest = fabsf(d->gyro_gain[i]) * (float)d->max_sum / min_denominator;
        gyro_bound = fmaxf(gyro_bound, largest + fabsf(d->gyro_bias[i]));
    }
    if (!(gyro_bound * alignment_gain(&c->gyro.alignment) <= DECODE_BOUND)) {
        return SENSOR_FRONTEND_ERROR_DECODE_RANGE;
    }
    return SENSOR_FRONTEND_OK;
}

static sensor_frontend_error_t validate(const sensor_frontend_config_t *c, derived_t *d)
{
    if (c == NULL) {
        return SENSOR_FRONTEND_ERROR_NULL;
    }
    if (!floats_finite(c)) {
        return SENSOR_FRONTEND_ERROR_NOT_FINITE;
    }
    if (c->oversample < 1u || c->oversample > SENSOR_FRONTEND_MAX_OVERSAMPLE) {
        return SENSOR_FRONTEND_ERROR_OVERSAMPLE;
    }
    if (!channel_map_valid(c->channel_map)) {
        return SENSOR_FRONTEND_ERROR_CHANNEL_MAP;
    }
    if (!(c->adc_vref_v > 0.0f) || !(c->accel_divider > 0.0f) || !(c->gyro_divider > 0.0f) ||
        !(c->accel_zero_v > 0.0f) || !(c->accel_v_per_g > 0.0f) || !(c->accel_range_g > 0.0f) ||
        !(c->gravity_mps2 > 0.0f) || !(c->gyro_ref_v > 0.0f) || !(c->gyro_v_per_dps > 0.0f) ||
        !(c->gyro_range_dps > 0.0f) || !(c->gyro_ref_tolerance > 0.0f) ||
        !(c->gyro_ref_tolerance < 1.0f)) {
        return SENSOR_FRONTEND_ERROR_SENSOR;
    }
    const float accel_range = c->accel_range_g * c->gravity_mps2;
    const float gyro_range = c->gyro_range_dps * DEG_TO_RAD;
    if (!calibration_valid(c->accel_a.offset_mps2, c->accel_a.scale, 4, accel_range,
                           &c->accel_a.alignment) ||
        !calibration_valid(c->accel_b.offset_mps2, c->accel_b.scale, 4, accel_range,
                           &c->accel_b.alignment) ||
        !calibration_valid(c->gyro.offset_radps, c->gyro.scale, 3, gyro_range,
                           &c->gyro.alignment)) {
        return SENSOR_FRONTEND_ERROR_CALIBRATION;
    }
    if (!(c->saturation_fraction > 0.0f) || !(c->saturation_fraction <= 1.0f) ||
        c->rail_margin_codes >= SENSOR_FRONTEND_ADC_CODES / 2u || c->rail_window_samples < 1u ||
        c->rail_window_samples > UINT16_MAX || c->constant_window_samples < 1u ||
        c->constant_window_samples > UINT16_MAX) {
        return SENSOR_FRONTEND_ERROR_DETECTION;
    }
    return derive(c, d);
}

sensor_frontend_error_t sensor_frontend_config_validate(const sensor_frontend_config_t *config)
{
    derived_t derived;
    return validate(config, &derived);
}

void sensor_frontend_reset(sensor_frontend_t *frontend)
{
    for (size_t c = 0; c < SENSOR_CHANNEL_COUNT; c++) {
        /* Above any valid sum: the first frame is never a repeat. */
        frontend->previous[c] = UINT32_MAX;
        frontend->rail_run[c] = 0;
        frontend->constant_run[c] = 0;
    }
}

sensor_frontend_error_t sensor_frontend_init(sensor_frontend_t *frontend,
                                             const sensor_frontend_config_t *config)
{
    if (frontend == NULL) {
        return SENSOR_FRONTEND_ERROR_NULL;
    }
    frontend->ready = false;
    derived_t d;
    sensor_frontend_error_t error = validate(config, &d);
    if (error != SENSOR_FRONTEND_OK) {
        return error;
    }
    const sensor_frontend_config_t *c = config;
    for (size_t ch = 0; ch < SENSOR_CHANNEL_COUNT; ch++) {
        frontend->channel_map[ch] = c->channel_map[ch];
    }
    frontend->max_sum = d.max_sum;
    /* One unsigned compare per range test: sum - low wraps around below low. */
    frontend->live_low_sum = d.rail_low_sum + 1u;
    frontend->live_span = d.rail_high_sum - d.rail_low_sum - 1u;
    frontend->ref_low_sum = d.ref_low_sum;
    frontend->ref_span = d.ref_high_sum - d.ref_low_sum;
    frontend->rail_window = (uint16_t)c->rail_window_samples;
    frontend->constant_window = (uint16_t)c->constant_window_samples;
    for (size_t ch = 0; ch < ACCEL_CHANNELS; ch++) {
        frontend->accel_zero_int[ch] = d.accel_zero_int[ch];
        frontend->accel_zero_frac[ch] = d.accel_zero_frac[ch];
        frontend->accel_gain[ch] = d.accel_gain[ch];
    }
    frontend->half_oversample = 0.5f * (float)c->oversample;
    for (size_t i = 0; i < 3; i++) {
        frontend->gyro_gain[i] = d.gyro_gain[i];
        frontend->gyro_bias[i] = d.gyro_bias[i];
        uint8_t dependency = 0;
        for (size_t j = 0; j < 3; j++) {
            frontend->accel_alignment[0][i][j] = c->accel_a.alignment[i][j];
            frontend->accel_alignment[1][i][j] = c->accel_b.alignment[i][j];
            frontend->gyro_alignment[i][j] = c->gyro.alignment[i][j];
            if (c->gyro.alignment[i][j] != 0.0f) {
                dependency = (uint8_t)(dependency | (1u << j));
            }
        }
        frontend->gyro_dependency[i] = dependency;
    }
    frontend->accel_limit_mps2 = c->saturation_fraction * c->accel_range_g * c->gravity_mps2;
    frontend->gyro_limit_radps = c->saturation_fraction * c->gyro_range_dps * DEG_TO_RAD;
    frontend->gyro_fault_radps = c->gyro_range_dps * DEG_TO_RAD;
    sensor_frontend_reset(frontend);
    frontend->ready = true;
    return SENSOR_FRONTEND_OK;
}

static vec3_t rotate(const float m[3][3], float x, float y, float z)
{
    return (vec3_t){m[0][0] * x + m[0][1] * y + m[0][2] * z,
                    m[1][0] * x + m[1][1] * y + m[1][2] * z,
                    m[2][0] * x + m[2][1] * y + m[2][2] * z};
}

/* Consecutive samples with the condition, saturating at the window: run == window is the
 * fault, and the counter never wraps. */
static uint16_t run_step(uint16_t run, bool condition, uint16_t window)
{
    uint16_t next = (uint16_t)(run + (run < window ? 1u : 0u));
    return condition ? next : 0u;
}

/* One point's three chip axes (channels base .. base + 3) into upper-arm axes. */
static vec3_t convert_point(const sensor_frontend_t *fe, const uint32_t sums[SENSOR_CHANNEL_COUNT],
                            size_t base, uint32_t faults, uint32_t rails, uint32_t *status)
{
    float s[4];
    uint32_t beyond = 0;
    for (size_t axis = 0; axis < 4; axis++) {
        size_t ch = base + axis;
        s[axis] = fe->accel_gain[ch] *
                  ((float)((int32_t)sums[ch] - fe->accel_zero_int[ch]) - fe->accel_zero_frac[ch]);
        if (fabsf(s[axis]) >= fe->accel_limit_mps2) {
            beyond |= 1u << ch;
        }
    }
    uint32_t x1 = 1u << (base + AXIS_X), x2 = 1u << (base + AXIS_X2);
    uint32_t used = 0xfu << base;
    float x = 0.5f * (s[AXIS_X] + s[AXIS_X2]);
    if ((faults & (x1 | x2)) == x2) {
        x = s[AXIS_X];
        used &= ~x2;
        *status |= SENSOR_FRONTEND_REDUNDANCY_LOST;
    } else if ((faults & (x1 | x2)) == x1) {
        x = s[AXIS_X2];
        used &= ~x1;
        *status |= SENSOR_FRONTEND_REDUNDANCY_LOST;
    }
    if ((faults & used) != 0) {
        *status |= SENSOR_FRONTEND_ACCEL_FAULT;
    }
    /* A dropped chip's rail or range says nothing about the point. */
    if (((rails | beyond) & used) != 0) {
        *status |= SENSOR_FRONTEND_ACCEL_SATURATED;
    }
    return rotate(fe->accel_alignment[base / 4u], x, s[AXIS_Y], s[AXIS_Z]);
}

static void not_ready(const sensor_frontend_t *fe, estimator_sample_t *out)
{
    float fault = fe != NULL && fe->ready ? fe->gyro_fault_radps : 150.0f * DEG_TO_RAD;
    out->accel_a_mps2 = (vec3_t){0.0f, 0.0f, 0.0f};
    out->accel_b_mps2 = (vec3_t){0.0f, 0.0f, 0.0f};
    out->gyro_radps = (vec3_t){fault, fault, fault};
    out->sensor_flags = ESTIMATOR_FLAG_ACCEL_SATURATED | ESTIMATOR_FLAG_GYRO_SATURATED |
                        ESTIMATOR_INPUT_GYRO_X_UNUSABLE | ESTIMATOR_INPUT_GYRO_Y_UNUSABLE |
                        ESTIMATOR_INPUT_GYRO_Z_UNUSABLE;
}

/* Clamps and maps the frame into sums[] (sensor channel order) and runs the rail and
 * constant detectors; returns the faulted channels, the channels at a rail in *rails. */
static uint32_t scan_channels(sensor_frontend_t *fe, const uint32_t counts[SENSOR_CHANNEL_COUNT],
                              uint32_t sums[SENSOR_CHANNEL_COUNT], uint32_t *rails,
                              uint32_t *status)
{
    uint32_t faults = 0;
    for (size_t ch = 0; ch < SENSOR_CHANNEL_COUNT; ch++) {
        uint32_t sum = counts[fe->channel_map[ch]];
        if (sum > fe->max_sum) {
            /* Not a sum of N 12-bit codes: a corrupt frame. Read it as the high rail. */
            sum = fe->max_sum;
            *status |= SENSOR_FRONTEND_COUNT_INVALID;
        }
        sums[ch] = sum;
        bool rail = sum - fe->live_low_sum >= fe->live_span;
        bool repeat = sum == fe->previous[ch];
        fe->previous[ch] = sum;
        if (!rail && !repeat) {
            /* The common case on a live channel: both runs broken. */
            fe->rail_run[ch] = 0;
            fe->constant_run[ch] = 0;
            continue;
        }
        fe->rail_run[ch] = run_step(fe->rail_run[ch], rail, fe->rail_window);
        fe->constant_run[ch] = run_step(fe->constant_run[ch], repeat, fe->constant_window);
        if (rail) {
            *rails |= 1u << ch;
        }
        if (fe->rail_run[ch] == fe->rail_window || fe->constant_run[ch] == fe->constant_window) {
            faults |= 1u << ch;
        }
    }
    return faults;
}

/* The gyro triad. A REF outside its window faults its axis at once, so the division never
 * sees a denominator under ref_low_sum + N/2 > 0; an unusable axis is never decoded. */
static vec3_t convert_gyro(const sensor_frontend_t *fe, const uint32_t sums[SENSOR_CHANNEL_COUNT],
                           uint32_t rails, uint32_t *faults, uint32_t *status,
                           uint32_t *unusable_outputs)
{
    float rate[3];
    uint32_t unusable = 0;
    for (size_t i = 0; i < 3; i++) {
        size_t rate_ch = SENSOR_CHANNEL_GYRO_X + i, ref_ch = SENSOR_CHANNEL_GYRO_REF_X + i;
        uint32_t ref = sums[ref_ch];
        if (ref - fe->ref_low_sum > fe->ref_span) {
            *faults |= 1u << ref_ch;
            *status |= SENSOR_FRONTEND_REF_IMPLAUSIBLE;
        }
        if ((*faults & ((1u << rate_ch) | (1u << ref_ch))) != 0) {
            unusable |= 1u << i;
            rate[i] = 0.0f;
            continue;
        }
        float difference = (float)((int32_t)sums[rate_ch] - (int32_t)ref);
        rate[i] =
            fe->gyro_gain[i] * difference / ((float)ref + fe->half_oversample) - fe->gyro_bias[i];
        if ((rails & (1u << rate_ch)) != 0 || fabsf(rate[i]) >= fe->gyro_limit_radps) {
            *status |= SENSOR_FRONTEND_GYRO_SATURATED;
        }
    }
    vec3_t gyro = rotate(fe->gyro_alignment, rate[0], rate[1], rate[2]);
    if (unusable != 0) {
        *status |= SENSOR_FRONTEND_GYRO_FAULT;
        if ((fe->gyro_dependency[0] & unusable) != 0) {
            gyro.x = fe->gyro_fault_radps;
            *unusable_outputs |= ESTIMATOR_INPUT_GYRO_X_UNUSABLE;
        }
        if ((fe->gyro_dependency[1] & unusable) != 0) {
            gyro.y = fe->gyro_fault_radps;
            *unusable_outputs |= ESTIMATOR_INPUT_GYRO_Y_UNUSABLE;
        }
        if ((fe->gyro_dependency[2] & unusable) != 0) {
            gyro.z = fe->gyro_fault_radps;
            *unusable_outputs |= ESTIMATOR_INPUT_GYRO_Z_UNUSABLE;
        }
    }
    return gyro;
}

uint32_t sensor_frontend_convert(sensor_frontend_t *frontend,
                                 const uint32_t counts[SENSOR_CHANNEL_COUNT],
                                 estimator_sample_t *out)
{
    if (frontend == NULL || !frontend->ready || counts == NULL || out == NULL) {
        if (out != NULL) {
            not_ready(frontend, out);
        }
        return SENSOR_FRONTEND_NOT_READY;
    }
    uint32_t status = 0, rails = 0;
    uint32_t sums[SENSOR_CHANNEL_COUNT];
    uint32_t faults = scan_channels(frontend, counts, sums, &rails, &status);
    uint32_t flags = 0;
    out->gyro_radps = convert_gyro(frontend, sums, rails, &faults, &status, &flags);
    out->accel_a_mps2 =
        convert_point(frontend, sums, SENSOR_CHANNEL_ACC_A_X, faults, rails, &status);
    out->accel_b_mps2 =
        convert_point(frontend, sums, SENSOR_CHANNEL_ACC_B_X, faults, rails, &status);
    if ((status & (SENSOR_FRONTEND_ACCEL_SATURATED | SENSOR_FRONTEND_ACCEL_FAULT)) != 0) {
        flags |= ESTIMATOR_FLAG_ACCEL_SATURATED;
    }
    if ((status & (SENSOR_FRONTEND_GYRO_SATURATED | SENSOR_FRONTEND_GYRO_FAULT)) != 0) {
        flags |= ESTIMATOR_FLAG_GYRO_SATURATED;
    }
    out->sensor_flags = flags;
    return status | faults;
}
