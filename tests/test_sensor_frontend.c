/* Sensor front end (docs/method.md): decode of ADC count sums, calibration, channel map,
 * saturation and channel-fault detection.
 *
 * The reference throughout is the decode of armpose.simulate.decode, written again here in
 * double: m = sum / N + 1/2, accelerometer (m * 3.3 / 4096 / (2/3) - 2.5) / 1.0 * 9.81,
 * gyro (2.5 / 12.5e-3) (m_rate / m_ref - 1) deg/s.
 *
 * Tolerances. The C decode is gain (float(sum - zero_int) - zero_frac) for an accelerometer
 * and gain (sum_rate - sum_ref) / (sum_ref + N/2) for a gyro: the count differences are exact,
 * so the error is that of the derived constants plus a rounding or two of the result. The
 * constants come from float inputs (3.3f, 2/3f, 9.81f, 12.5e-3f, pi/180: <= 3e-8 relative
 * each) through <= 4 roundings (6e-8 each): <= 3e-7 relative. The zero code (2068.7 codes, a
 * 24.5 m/s^2 span) inherits <= 1.6e-7 of it, <= 4e-6 m/s^2; the gain <= 3e-7 of the value.
 * Hence 5e-6 + 3e-7 |a| m/s^2 (the golden vectors' worst is 2.9e-6), a few float ulps of the
 * +-16.7 m/s^2 range (ulp(16) = 1.9e-6). A rate has no zero term (equal sums decode to exactly
 * 0): 4e-7 |w| + 1e-9 rad/s (golden worst: 1.5 ulp). */
#include "test_support.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "armpose/sensor_frontend.h"

/* What a front end that cannot convert reports: both sensors saturated, no gyro axis usable. */
#define ALL_UNUSABLE                                                     \
    (ESTIMATOR_FLAG_ACCEL_SATURATED | ESTIMATOR_FLAG_GYRO_SATURATED |    \
     ESTIMATOR_INPUT_GYRO_X_UNUSABLE | ESTIMATOR_INPUT_GYRO_Y_UNUSABLE | \
     ESTIMATOR_INPUT_GYRO_Z_UNUSABLE)

#define GOLDEN_PATH TEST_SOURCE_DIR "/golden/frontend.csv"
#define PI_D 3.14159265358979323846
#define ACCEL_TOL_ABS 5e-6
#define ACCEL_TOL_REL 3e-7
#define GYRO_TOL_ABS 1e-9
#define GYRO_TOL_REL 4e-7
#define LIMIT_ACCEL_D (0.97 * 1.7 * 9.81)
#define LIMIT_GYRO_D (0.97 * 150.0 * PI_D / 180.0)
#define FAULT_RATE_F (150.0f * 0.01745329251994329577f)

enum {
    N_DEFAULT = 4,
    WINDOW = 50
};

/* --- double references ------------------------------------------------------------------ */

static double ref_accel(double sum, double n)
{
    double volts = (sum / n + 0.5) * 3.3 / 4096.0 / (2.0 / 3.0);
    return (volts - 2.5) / 1.0 * 9.81;
}

static double ref_gyro(double rate, double ref, double n)
{
    return (2.5 / 12.5e-3) * ((rate / n + 0.5) / (ref / n + 0.5) - 1.0) * PI_D / 180.0;
}

static double accel_tol(double expected)
{
    return ACCEL_TOL_ABS + ACCEL_TOL_REL * fabs(expected);
}

static double gyro_tol(double expected)
{
    return GYRO_TOL_ABS + GYRO_TOL_REL * fabs(expected);
}

static void check_close(double actual, double expected, double tolerance, const char *what, int row,
                        const char *file, int line)
{
    if (!(fabs(actual - expected) <= tolerance)) {
        print_error("%s (row %d) = %.9g, expected %.9g within %.3g (off by %.3g)\n", what, row,
                    actual, expected, tolerance, fabs(actual - expected));
        _fail(file, line);
    }
}
#define CHECK_CLOSE(actual, expected, tolerance, row) \
    check_close((double)(actual), (expected), (tolerance), #actual, (row), __FILE__, __LINE__)

static bool vec_finite(vec3_t v)
{
    return isfinite(v.x) && isfinite(v.y) && isfinite(v.z);
}

static void assert_sample_finite(const estimator_sample_t *s)
{
    assert_true(vec_finite(s->accel_a_mps2));
    assert_true(vec_finite(s->accel_b_mps2));
    assert_true(vec_finite(s->gyro_radps));
}

/* Nominal decode of a logical frame in double: what the default configuration must give. */
static void ref_sample(const uint32_t sums[SENSOR_CHANNEL_COUNT], double n, double acc_a[3],
                       double acc_b[3], double gyro[3])
{
    double *points[2] = {acc_a, acc_b};
    for (int p = 0; p < 2; p++) {
        const uint32_t *s = &sums[4 * p];
        points[p][0] = 0.5 * (ref_accel(s[0], n) + ref_accel(s[3], n));
        points[p][1] = ref_accel(s[1], n);
        points[p][2] = ref_accel(s[2], n);
    }
    for (int i = 0; i < 3; i++) {
        gyro[i] = ref_gyro(sums[SENSOR_CHANNEL_GYRO_X + i], sums[SENSOR_CHANNEL_GYRO_REF_X + i], n);
    }
}

static void check_against_reference(const estimator_sample_t *out,
                                    const uint32_t sums[SENSOR_CHANNEL_COUNT], double n, int row)
{
    double a[3], b[3], g[3];
    ref_sample(sums, n, a, b, g);
    CHECK_CLOSE(out->accel_a_mps2.x, a[0], accel_tol(a[0]), row);
    CHECK_CLOSE(out->accel_a_mps2.y, a[1], accel_tol(a[1]), row);
    CHECK_CLOSE(out->accel_a_mps2.z, a[2], accel_tol(a[2]), row);
    CHECK_CLOSE(out->accel_b_mps2.x, b[0], accel_tol(b[0]), row);
    CHECK_CLOSE(out->accel_b_mps2.y, b[1], accel_tol(b[1]), row);
    CHECK_CLOSE(out->accel_b_mps2.z, b[2], accel_tol(b[2]), row);
    CHECK_CLOSE(out->gyro_radps.x, g[0], gyro_tol(g[0]), row);
    CHECK_CLOSE(out->gyro_radps.y, g[1], gyro_tol(g[1]), row);
    CHECK_CLOSE(out->gyro_radps.z, g[2], gyro_tol(g[2]), row);
}

/* --- frames ----------------------------------------------------------------------------- */

/* A quiet arm: every accelerometer near zero g, every gyro near rest, REF at 2.5 V. Sample k
 * adds a dither that changes every channel on every sample (real channels carry ADC noise),
 * so that only the channel a test holds constant can look stuck. */
static void live_frame(uint32_t sums[SENSOR_CHANNEL_COUNT], uint32_t n, uint32_t k)
{
    for (uint32_t c = 0; c < SENSOR_CHANNEL_COUNT; c++) {
        sums[c] = n * 2068u + (k + c) % 3u;
    }
    /* Some signal, so that each axis decodes to its own value. */
    sums[SENSOR_CHANNEL_ACC_A_Z] += n * 800u;
    sums[SENSOR_CHANNEL_ACC_B_Y] -= n * 300u;
    sums[SENSOR_CHANNEL_GYRO_Y] += n * 150u;
}

static sensor_frontend_t frontend_default(void)
{
    sensor_frontend_config_t config;
    sensor_frontend_config_default(&config);
    sensor_frontend_t fe;
    assert_int_equal(sensor_frontend_init(&fe, &config), SENSOR_FRONTEND_OK);
    return fe;
}

static uint32_t convert(sensor_frontend_t *fe, const uint32_t sums[SENSOR_CHANNEL_COUNT],
                        estimator_sample_t *out)
{
    *out = (estimator_sample_t){.dt_s = 1e-3f};
    uint32_t status = sensor_frontend_convert(fe, sums, out);
    assert_sample_finite(out);
    return status;
}

/* --- tests ------------------------------------------------------------------------------ */

static void test_default_config_is_valid(void **state)
{
    (void)state;
    sensor_frontend_config_t config;
    sensor_frontend_config_default(&config);
    assert_int_equal(sensor_frontend_config_validate(&config), SENSOR_FRONTEND_OK);
    for (int e = SENSOR_FRONTEND_OK; e <= SENSOR_FRONTEND_ERROR_DECODE_RANGE; e++) {
        const char *text = sensor_frontend_error_string((sensor_frontend_error_t)e);
        assert_non_null(text);
        assert_string_not_equal(text, "unknown error");
    }
}

/* Values pinned from armpose.simulate.decode (python, float64), N = 4. */
static void test_decode_known_counts(void **state)
{
    (void)state;
    sensor_frontend_t fe = frontend_default();
    const uint32_t sums[SENSOR_CHANNEL_COUNT] = {8275,  11000, 0,     8301, 16380, 5000, 8274,
                                                 16380, 8275,  10000, 6000, 8275,  8276, 8100};
    estimator_sample_t out;
    uint32_t status = convert(&fe, sums, &out);
    assert_near(out.accel_a_mps2.x, 0.0452059937f, (float)accel_tol(0.045));
    assert_near(out.accel_a_mps2.y, 8.08313104f, (float)accel_tol(8.08));
    assert_near(out.accel_a_mps2.z, -24.5190723f, (float)accel_tol(24.5));
    assert_near(out.accel_b_mps2.x, 24.0285723f, (float)accel_tol(24.0));
    assert_near(out.accel_b_mps2.y, -9.69988898f, (float)accel_tol(9.7));
    assert_near(out.accel_b_mps2.z, 0.00371228027f, (float)accel_tol(0.0037));
    /* Equal rate and REF sums are exactly zero rate, whatever the rounding of the gain. */
    assert_true(out.gyro_radps.x == 0.0f);
    assert_near(out.gyro_radps.y, 0.726974542f, (float)gyro_tol(0.73));
    assert_near(out.gyro_radps.z, -0.90476214f, (float)gyro_tol(0.9));
    /* The same frame against the double reference. */
    check_against_reference(&out, sums, N_DEFAULT, 0);
    /* acc_a_z at 0 and acc_b_x at 4095: rails and beyond the range, both saturated. */
    assert_true(status & SENSOR_FRONTEND_ACCEL_SATURATED);
    assert_false(status & (SENSOR_FRONTEND_GYRO_SATURATED | SENSOR_FRONTEND_CHANNEL_FAULTS));
    assert_int_equal(out.sensor_flags, ESTIMATOR_FLAG_ACCEL_SATURATED);
}

/* --- golden vectors --------------------------------------------------------------------- */

static const char golden_header[] =
    "case,oversample,t,adc_acc_a_x,adc_acc_a_y,adc_acc_a_z,adc_acc_a_x2,adc_acc_b_x,adc_acc_b_y,"
    "adc_acc_b_z,adc_acc_b_x2,adc_gyro_x,adc_gyro_y,adc_gyro_z,adc_gyro_ref_x,adc_gyro_ref_y,"
    "adc_gyro_ref_z,acc_a_x,acc_a_y,acc_a_z,acc_b_x,acc_b_y,acc_b_z,gyro_x,gyro_y,gyro_z";

typedef struct {
    int case_index;
    uint32_t oversample;
    uint32_t sums[SENSOR_CHANNEL_COUNT];
    double si[9]; /* acc_a xyz, acc_b xyz, gyro xyz */
} golden_row_t;

static bool parse_golden_row(const char *line, golden_row_t *row)
{
    double v[3 + SENSOR_CHANNEL_COUNT + 9];
    const char *p = line;
    for (size_t i = 0; i < sizeof v / sizeof v[0]; i++) {
        char *end;
        v[i] = strtod(p, &end);
        if (end == p || (*end != ',' && *end != '\n' && *end != '\0')) {
            return false;
        }
        p = *end == ',' ? end + 1 : end;
    }
    row->case_index = (int)v[0];
    row->oversample = (uint32_t)v[1];
    for (int c = 0; c < SENSOR_CHANNEL_COUNT; c++) {
        row->sums[c] = (uint32_t)v[3 + c];
    }
    memcpy(row->si, &v[3 + SENSOR_CHANNEL_COUNT], sizeof row->si);
    return true;
}

/* Whether some used chip axis decodes (in double) beyond the saturation limit. None of the
 * golden values lies within 1e-4 m/s^2 of it (checked below), so float and double agree. */
static bool ref_accel_saturated(const uint32_t sums[SENSOR_CHANNEL_COUNT], double n, int *ambiguous)
{
    bool saturated = false;
    for (int c = 0; c < 8; c++) {
        double a = fabs(ref_accel(sums[c], n));
        saturated = saturated || a >= LIMIT_ACCEL_D;
        *ambiguous += fabs(a - LIMIT_ACCEL_D) < 1e-4;
    }
    return saturated;
}

static void test_golden_vectors_match_simulator_decode(void **state)
{
    (void)state;
    FILE *f = fopen(GOLDEN_PATH, "r");
    if (f == NULL) {
        fail_msg("cannot open %s", GOLDEN_PATH);
    }
    char line[1024];
    bool header_seen = false;
    int rows[3] = {0, 0, 0}, saturated_rows[3] = {0, 0, 0}, ambiguous = 0;
    int current_case = -1;
    sensor_frontend_t fe;
    while (fgets(line, sizeof line, f) != NULL) {
        if (line[0] == '#') {
            continue;
        }
        if (!header_seen) {
            line[strcspn(line, "\r\n")] = '\0';
            assert_string_equal(line, golden_header);
            header_seen = true;
            continue;
        }
        golden_row_t row;
        if (!parse_golden_row(line, &row)) {
            fail_msg("unreadable golden row: %s", line);
        }
        assert_in_range(row.case_index, 0, 2);
        if (row.case_index != current_case) {
            /* A new session: its own oversampling, fresh detectors. */
            sensor_frontend_config_t config;
            sensor_frontend_config_default(&config);
            config.oversample = row.oversample;
            assert_int_equal(sensor_frontend_init(&fe, &config), SENSOR_FRONTEND_OK);
            current_case = row.case_index;
        }
        int index = rows[row.case_index]++;
        estimator_sample_t out;
        uint32_t status = convert(&fe, row.sums, &out);
        const vec3_t *vectors[3] = {&out.accel_a_mps2, &out.accel_b_mps2, &out.gyro_radps};
        for (int i = 0; i < 9; i++) {
            const vec3_t *v = vectors[i / 3];
            float actual = i % 3 == 0 ? v->x : i % 3 == 1 ? v->y : v->z;
            double tol = i < 6 ? accel_tol(row.si[i]) : gyro_tol(row.si[i]);
            check_close((double)actual, row.si[i], tol, "golden SI column", index, __FILE__,
                        __LINE__);
        }
        /* Real signals: never a channel fault, an implausible REF or a bad count. */
        assert_int_equal(status & (SENSOR_FRONTEND_CHANNEL_FAULTS | SENSOR_FRONTEND_ACCEL_FAULT |
                                   SENSOR_FRONTEND_GYRO_FAULT | SENSOR_FRONTEND_REF_IMPLAUSIBLE |
                                   SENSOR_FRONTEND_COUNT_INVALID),
                         0);
        bool expect_accel = ref_accel_saturated(row.sums, row.oversample, &ambiguous);
        assert_int_equal((status & SENSOR_FRONTEND_ACCEL_SATURATED) != 0, expect_accel);
        assert_int_equal((out.sensor_flags & ESTIMATOR_FLAG_ACCEL_SATURATED) != 0, expect_accel);
        saturated_rows[row.case_index] += expect_accel;
        /* Every golden rate stays below 1.7 rad/s, far inside the 2.54 rad/s limit. */
        assert_false(status & SENSOR_FRONTEND_GYRO_SATURATED);
    }
    fclose(f);
    assert_true(header_seen);
    assert_int_equal(rows[0], 500);
    assert_int_equal(rows[1], 500);
    assert_int_equal(rows[2], 200);
    assert_int_equal(ambiguous, 0);
    /* The wall slice drives an accelerometer to its range for 10 samples; the fast ones never. */
    assert_int_equal(saturated_rows[0], 0);
    assert_int_equal(saturated_rows[1], 10);
    assert_int_equal(saturated_rows[2], 0);
}

/* --- decode details --------------------------------------------------------------------- */

static void test_redundant_x_is_averaged(void **state)
{
    (void)state;
    sensor_frontend_t fe = frontend_default();
    uint32_t sums[SENSOR_CHANNEL_COUNT];
    live_frame(sums, N_DEFAULT, 0);
    sums[SENSOR_CHANNEL_ACC_A_X] = 4 * 2068 + 400;
    sums[SENSOR_CHANNEL_ACC_A_X2] = 4 * 2068 - 120;
    sums[SENSOR_CHANNEL_ACC_B_X] = 4 * 2300;
    sums[SENSOR_CHANNEL_ACC_B_X2] = 4 * 2100;
    estimator_sample_t out;
    convert(&fe, sums, &out);
    double a = 0.5 * (ref_accel(4 * 2068 + 400, 4) + ref_accel(4 * 2068 - 120, 4));
    double b = 0.5 * (ref_accel(4 * 2300, 4) + ref_accel(4 * 2100, 4));
    CHECK_CLOSE(out.accel_a_mps2.x, a, accel_tol(a), 0);
    CHECK_CLOSE(out.accel_b_mps2.x, b, accel_tol(b), 0);
    /* Neither chip alone: the mean is 65 and 100 codes (0.77, 1.19 m/s^2) from the first. */
    assert_true(fabs((double)out.accel_a_mps2.x - ref_accel(4 * 2068 + 400, 4)) > 0.75);
    assert_true(fabs((double)out.accel_b_mps2.x - ref_accel(4 * 2300, 4)) > 1.15);
}

/* A faulted x chip is dropped and its partner used alone: the point stays usable. */
static void test_redundant_x_survives_one_faulted_chip(void **state)
{
    (void)state;
    sensor_frontend_t fe = frontend_default();
    uint32_t sums[SENSOR_CHANNEL_COUNT];
    estimator_sample_t out;
    const uint32_t x1 = 4 * 2068 + 400, x2_stuck = 4 * 2068 - 120;
    uint32_t k = 0;
    /* x2 frozen: the first frame sets the value, then WINDOW repeats raise the fault. */
    for (; k <= WINDOW; k++) {
        live_frame(sums, N_DEFAULT, k);
        sums[SENSOR_CHANNEL_ACC_A_X] = x1 + k % 2u;
        sums[SENSOR_CHANNEL_ACC_A_X2] = x2_stuck;
        uint32_t status = convert(&fe, sums, &out);
        if (k < WINDOW) {
            assert_int_equal(status & SENSOR_FRONTEND_CHANNEL_FAULTS, 0);
            double mean = 0.5 * (ref_accel(x1 + k % 2u, 4) + ref_accel(x2_stuck, 4));
            CHECK_CLOSE(out.accel_a_mps2.x, mean, accel_tol(mean), (int)k);
        }
    }
    uint32_t status = sensor_frontend_convert(&fe, sums, &out);
    assert_int_equal(status & SENSOR_FRONTEND_CHANNEL_FAULTS,
                     SENSOR_FRONTEND_CHANNEL_FAULT(SENSOR_CHANNEL_ACC_A_X2));
    assert_true(status & SENSOR_FRONTEND_REDUNDANCY_LOST);
    assert_false(status & (SENSOR_FRONTEND_ACCEL_FAULT | SENSOR_FRONTEND_ACCEL_SATURATED));
    assert_int_equal(out.sensor_flags, 0);
    double alone = ref_accel(sums[SENSOR_CHANNEL_ACC_A_X], 4);
    CHECK_CLOSE(out.accel_a_mps2.x, alone, accel_tol(alone), 0);

    /* The other chip at a rail: saturated while it might be real, dropped once it is stuck;
     * the dropped chip's rail then no longer counts as saturation. */
    sensor_frontend_reset(&fe);
    for (k = 0; k < WINDOW; k++) {
        live_frame(sums, N_DEFAULT, k);
        sums[SENSOR_CHANNEL_ACC_B_X] = 4 * 4095;
        status = convert(&fe, sums, &out);
        if (k + 1 < WINDOW) {
            assert_int_equal(status & SENSOR_FRONTEND_CHANNEL_FAULTS, 0);
            assert_true(status & SENSOR_FRONTEND_ACCEL_SATURATED);
        }
    }
    assert_int_equal(status & SENSOR_FRONTEND_CHANNEL_FAULTS,
                     SENSOR_FRONTEND_CHANNEL_FAULT(SENSOR_CHANNEL_ACC_B_X));
    assert_false(status & (SENSOR_FRONTEND_ACCEL_SATURATED | SENSOR_FRONTEND_ACCEL_FAULT));
    alone = ref_accel(sums[SENSOR_CHANNEL_ACC_B_X2], 4);
    CHECK_CLOSE(out.accel_b_mps2.x, alone, accel_tol(alone), 0);

    /* Both x chips of a point faulted: no x left, the point is unusable. */
    for (k = 0; k <= WINDOW; k++) {
        live_frame(sums, N_DEFAULT, k);
        sums[SENSOR_CHANNEL_ACC_B_X] = 4 * 4095;
        sums[SENSOR_CHANNEL_ACC_B_X2] = 4 * 2000;
        status = convert(&fe, sums, &out);
    }
    assert_true(status & SENSOR_FRONTEND_ACCEL_FAULT);
    assert_true(out.sensor_flags & ESTIMATOR_FLAG_ACCEL_SATURATED);

    /* Recovery: both chips move again, both bits clear on that frame, x is the mean again. */
    live_frame(sums, N_DEFAULT, k);
    status = convert(&fe, sums, &out);
    assert_int_equal(status, 0);
    assert_int_equal(out.sensor_flags, 0);
    check_against_reference(&out, sums, N_DEFAULT, (int)k);
}

/* s = scale (u - offset) per chip axis, x = mean of the two x chips, out = alignment s. */
static void ref_calibrated_point(const uint32_t *s, double n, const sensor_accel_calibration_t *cal,
                                 double out[3])
{
    double chip[4];
    for (int i = 0; i < 4; i++) {
        chip[i] = (double)cal->scale[i] * (ref_accel(s[i], n) - (double)cal->offset_mps2[i]);
    }
    double v[3] = {0.5 * (chip[0] + chip[3]), chip[1], chip[2]};
    for (int r = 0; r < 3; r++) {
        out[r] = (double)cal->alignment[r][0] * v[0] + (double)cal->alignment[r][1] * v[1] +
                 (double)cal->alignment[r][2] * v[2];
    }
}

/* A small rotation (10 deg about z, 3 deg about x) with a little skew, as a calibration fit
 * would give. */
static void set_alignment(float m[3][3], float skew)
{
    const float c = 0.98480775f, s = 0.17364818f, cx = 0.99862953f, sx = 0.05233596f;
    const float rz[3][3] = {{c, -s, 0.0f}, {s, c, 0.0f}, {0.0f, 0.0f, 1.0f}};
    const float rx[3][3] = {{1.0f, 0.0f, 0.0f}, {0.0f, cx, -sx}, {0.0f, sx, cx}};
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            m[i][j] = rz[i][0] * rx[0][j] + rz[i][1] * rx[1][j] + rz[i][2] * rx[2][j];
        }
    }
    m[0][1] += skew;
    m[2][0] -= skew;
}

static void test_custom_calibration(void **state)
{
    (void)state;
    sensor_frontend_config_t config;
    sensor_frontend_config_default(&config);
    const float offsets[4] = {0.12f, -0.31f, 0.05f, -0.08f},
                scales[4] = {1.02f, 0.97f, -1.01f, 0.995f};
    for (int i = 0; i < 4; i++) {
        config.accel_a.offset_mps2[i] = offsets[i];
        config.accel_a.scale[i] = scales[i];
        config.accel_b.offset_mps2[i] = -2.0f * offsets[i];
        config.accel_b.scale[i] = 2.0f - scales[i];
    }
    set_alignment(config.accel_a.alignment, 0.01f);
    set_alignment(config.accel_b.alignment, -0.02f);
    const float gyro_offsets[3] = {0.021f, -0.013f, 0.007f}, gyro_scales[3] = {1.03f, 0.98f, 1.0f};
    for (int i = 0; i < 3; i++) {
        config.gyro.offset_radps[i] = gyro_offsets[i];
        config.gyro.scale[i] = gyro_scales[i];
    }
    set_alignment(config.gyro.alignment, 0.005f);
    sensor_frontend_t fe;
    assert_int_equal(sensor_frontend_init(&fe, &config), SENSOR_FRONTEND_OK);

    test_rng_t rng = test_rng_seeded(77);
    for (int k = 0; k < 500; k++) {
        uint32_t sums[SENSOR_CHANNEL_COUNT];
        /* Accelerometers within +-1.2 g, rates within +-100 deg/s, REF within +-4%. */
        for (int c = 0; c < 8; c++) {
            sums[c] = (uint32_t)(4.0f * test_uniform(&rng, 1080.0f, 3060.0f));
        }
        for (int i = 0; i < 3; i++) {
            uint32_t ref = (uint32_t)(4.0f * test_uniform(&rng, 1985.0f, 2150.0f));
            sums[SENSOR_CHANNEL_GYRO_REF_X + i] = ref;
            sums[SENSOR_CHANNEL_GYRO_X + i] =
                (uint32_t)((float)ref * (1.0f + test_uniform(&rng, -0.5f, 0.5f)));
        }
        estimator_sample_t out;
        uint32_t status = convert(&fe, sums, &out);
        assert_int_equal(status & ~(uint32_t)SENSOR_FRONTEND_ACCEL_SATURATED, 0);
        double a[3], b[3], g[3], rate[3];
        ref_calibrated_point(&sums[0], 4, &config.accel_a, a);
        ref_calibrated_point(&sums[4], 4, &config.accel_b, b);
        for (int i = 0; i < 3; i++) {
            rate[i] = (double)gyro_scales[i] *
                      (ref_gyro(sums[8 + i], sums[11 + i], 4) - (double)gyro_offsets[i]);
        }
        for (int r = 0; r < 3; r++) {
            g[r] = (double)config.gyro.alignment[r][0] * rate[0] +
                   (double)config.gyro.alignment[r][1] * rate[1] +
                   (double)config.gyro.alignment[r][2] * rate[2];
        }
        /* The alignment adds three products of ~25 m/s^2 (three roundings each), the
         * calibrated constants a rounding or two: 4e-6 more than the plain decode. */
        CHECK_CLOSE(out.accel_a_mps2.x, a[0], accel_tol(25.0) + 4e-6, k);
        CHECK_CLOSE(out.accel_a_mps2.y, a[1], accel_tol(25.0) + 4e-6, k);
        CHECK_CLOSE(out.accel_a_mps2.z, a[2], accel_tol(25.0) + 4e-6, k);
        CHECK_CLOSE(out.accel_b_mps2.x, b[0], accel_tol(25.0) + 4e-6, k);
        CHECK_CLOSE(out.accel_b_mps2.y, b[1], accel_tol(25.0) + 4e-6, k);
        CHECK_CLOSE(out.accel_b_mps2.z, b[2], accel_tol(25.0) + 4e-6, k);
        CHECK_CLOSE(out.gyro_radps.x, g[0], gyro_tol(2.0) + 5e-7, k);
        CHECK_CLOSE(out.gyro_radps.y, g[1], gyro_tol(2.0) + 5e-7, k);
        CHECK_CLOSE(out.gyro_radps.z, g[2], gyro_tol(2.0) + 5e-7, k);
    }
}

/* Saturation is judged on each chip axis before the alignment: the chip clips at its own
 * range, whatever the rotation makes of it. */
static void test_saturation_is_judged_before_alignment(void **state)
{
    (void)state;
    sensor_frontend_config_t config;
    sensor_frontend_config_default(&config);
    const float h = 0.70710678f;
    const float rotation[3][3] = {{h, -h, 0.0f}, {h, h, 0.0f}, {0.0f, 0.0f, 1.0f}};
    memcpy(config.accel_a.alignment, rotation, sizeof rotation);
    sensor_frontend_t fe;
    assert_int_equal(sensor_frontend_init(&fe, &config), SENSOR_FRONTEND_OK);
    uint32_t sums[SENSOR_CHANNEL_COUNT];
    live_frame(sums, N_DEFAULT, 0);
    sums[SENSOR_CHANNEL_ACC_A_Z] = 4 * 2068;
    /* Chip y at 1.0 of the limit: out x and y are 0.71 of it, still saturated. */
    sums[SENSOR_CHANNEL_ACC_A_Y] = 4 * 3460;
    assert_true(ref_accel(4 * 3460, 4) > LIMIT_ACCEL_D);
    estimator_sample_t out;
    uint32_t status = convert(&fe, sums, &out);
    assert_true(fabsf(out.accel_a_mps2.x) < 0.75f * (float)LIMIT_ACCEL_D);
    assert_true(fabsf(out.accel_a_mps2.y) < 0.75f * (float)LIMIT_ACCEL_D);
    assert_true(status & SENSOR_FRONTEND_ACCEL_SATURATED);
}

static void test_channel_map_permutation(void **state)
{
    (void)state;
    sensor_frontend_config_t config;
    sensor_frontend_config_default(&config);
    /* A board whose ADC scan order is different: channel c is read at adc[(5 c + 3) % 14]. */
    for (uint32_t c = 0; c < SENSOR_CHANNEL_COUNT; c++) {
        config.channel_map[c] = (uint8_t)((5u * c + 3u) % SENSOR_CHANNEL_COUNT);
    }
    sensor_frontend_t mapped, plain = frontend_default();
    assert_int_equal(sensor_frontend_init(&mapped, &config), SENSOR_FRONTEND_OK);
    for (uint32_t k = 0; k < 3 * WINDOW; k++) {
        uint32_t sums[SENSOR_CHANNEL_COUNT], adc[SENSOR_CHANNEL_COUNT];
        live_frame(sums, N_DEFAULT, k);
        /* A stuck REF z in the second half, so that faults map through too. */
        if (k >= WINDOW) {
            sums[SENSOR_CHANNEL_GYRO_REF_Z] = 4 * 2068;
        }
        for (uint32_t c = 0; c < SENSOR_CHANNEL_COUNT; c++) {
            adc[config.channel_map[c]] = sums[c];
        }
        estimator_sample_t a, b;
        uint32_t status_mapped = convert(&mapped, adc, &a);
        uint32_t status_plain = convert(&plain, sums, &b);
        assert_int_equal(status_mapped, status_plain);
        assert_memory_equal(&a, &b, sizeof a);
        /* The plain front end fed the scrambled frame would read other channels. */
        if (k == 0) {
            estimator_sample_t c;
            sensor_frontend_t other = frontend_default();
            convert(&other, adc, &c);
            assert_true(memcmp(&c, &b, sizeof c) != 0);
        }
    }
}

/* The decode depends on the mean code: N = 1 and N = 64 with sums N times a code agree with
 * N = 4, and N * 4095 is the largest valid sum. */
static void test_oversample_range(void **state)
{
    (void)state;
    const uint32_t factors[] = {1, 4, 64};
    estimator_sample_t first;
    for (size_t f = 0; f < 3; f++) {
        uint32_t n = factors[f];
        sensor_frontend_config_t config;
        sensor_frontend_config_default(&config);
        config.oversample = n;
        sensor_frontend_t fe;
        assert_int_equal(sensor_frontend_init(&fe, &config), SENSOR_FRONTEND_OK);
        uint32_t sums[SENSOR_CHANNEL_COUNT];
        live_frame(sums, 1, 0);
        for (int c = 0; c < SENSOR_CHANNEL_COUNT; c++) {
            sums[c] *= n;
        }
        estimator_sample_t out;
        uint32_t status = convert(&fe, sums, &out);
        assert_int_equal(status, 0);
        check_against_reference(&out, sums, n, (int)n);
        if (f == 0) {
            first = out;
        } else {
            assert_vec3_near(out.accel_a_mps2, first.accel_a_mps2, 2.0f * (float)ACCEL_TOL_ABS);
            assert_vec3_near(out.gyro_radps, first.gyro_radps, 1e-6f);
        }
        /* N * 4095 is a valid sum (a rail); one more cannot come from N 12-bit codes. */
        sums[SENSOR_CHANNEL_ACC_A_Y] = n * 4095u;
        status = convert(&fe, sums, &out);
        assert_false(status & SENSOR_FRONTEND_COUNT_INVALID);
        sums[SENSOR_CHANNEL_ACC_A_Y] = n * 4095u + 1u;
        status = convert(&fe, sums, &out);
        assert_true(status & SENSOR_FRONTEND_COUNT_INVALID);
        assert_true(status & SENSOR_FRONTEND_ACCEL_SATURATED);
        double rail = ref_accel(n * 4095.0, n);
        CHECK_CLOSE(out.accel_a_mps2.y, rail, accel_tol(rail), 0);
    }
}

static void test_invalid_counts_are_clamped(void **state)
{
    (void)state;
    sensor_frontend_t fe = frontend_default();
    uint32_t sums[SENSOR_CHANNEL_COUNT];
    live_frame(sums, N_DEFAULT, 0);
    sums[SENSOR_CHANNEL_GYRO_X] = UINT32_MAX;
    sums[SENSOR_CHANNEL_ACC_B_Z] = 0x80000000u;
    estimator_sample_t out;
    uint32_t status = convert(&fe, sums, &out);
    assert_true(status & SENSOR_FRONTEND_COUNT_INVALID);
    assert_true(status & SENSOR_FRONTEND_GYRO_SATURATED);
    assert_true(status & SENSOR_FRONTEND_ACCEL_SATURATED);
    double rate = ref_gyro(4 * 4095.0, sums[SENSOR_CHANNEL_GYRO_REF_X], 4);
    CHECK_CLOSE(out.gyro_radps.x, rate, gyro_tol(rate), 0);
    assert_int_equal(out.sensor_flags,
                     ESTIMATOR_FLAG_ACCEL_SATURATED | ESTIMATOR_FLAG_GYRO_SATURATED);
}

/* --- saturation ------------------------------------------------------------------------- */

/* Rails alone: with ranges wide enough that the rail codes decode within them, only the
 * count-level test can flag. Margin 32 codes, N = 4: sum <= 128 or >= 4 * 4063 = 16252. */
static void test_saturation_at_count_rails(void **state)
{
    (void)state;
    sensor_frontend_config_t config;
    sensor_frontend_config_default(&config);
    config.accel_range_g = 3.0f;
    config.gyro_range_dps = 250.0f;
    sensor_frontend_t fe;
    assert_int_equal(sensor_frontend_init(&fe, &config), SENSOR_FRONTEND_OK);
    /* The rail codes decode inside the widened ranges (2.5 g, 200 deg/s < 0.97 of them). */
    assert_true(fabs(ref_accel(0, 4)) < 0.97 * 3.0 * 9.81);
    assert_true(fabs(ref_gyro(0, 4 * 2068, 4)) < 0.97 * 250.0 * PI_D / 180.0);
    const struct {
        uint32_t sum;
        bool rail;
    } cases[] = {{128, true},   {129, false}, {16251, false},
                 {16252, true}, {0, true},    {16380, true}};
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        uint32_t sums[SENSOR_CHANNEL_COUNT];
        estimator_sample_t out;
        sensor_frontend_reset(&fe);
        live_frame(sums, N_DEFAULT, 0);
        sums[SENSOR_CHANNEL_ACC_B_Y] = cases[i].sum;
        uint32_t status = convert(&fe, sums, &out);
        assert_int_equal((status & SENSOR_FRONTEND_ACCEL_SATURATED) != 0, cases[i].rail);
        assert_int_equal(out.sensor_flags, cases[i].rail ? ESTIMATOR_FLAG_ACCEL_SATURATED : 0u);
        assert_false(status & SENSOR_FRONTEND_GYRO_SATURATED);

        sensor_frontend_reset(&fe);
        live_frame(sums, N_DEFAULT, 0);
        sums[SENSOR_CHANNEL_GYRO_Z] = cases[i].sum;
        status = convert(&fe, sums, &out);
        assert_int_equal((status & SENSOR_FRONTEND_GYRO_SATURATED) != 0, cases[i].rail);
        assert_int_equal(out.sensor_flags, cases[i].rail ? ESTIMATOR_FLAG_GYRO_SATURATED : 0u);
        assert_false(status & SENSOR_FRONTEND_ACCEL_SATURATED);
        /* A saturated rate is still decoded, not replaced: the estimator drops it by value. */
        double rate = ref_gyro(cases[i].sum, sums[SENSOR_CHANNEL_GYRO_REF_Z], 4);
        CHECK_CLOSE(out.gyro_radps.z, rate, gyro_tol(rate), (int)i);
    }
}

/* First sum (stepping by `step` from `start`) whose double decode reaches the limit. */
static uint32_t first_reaching(double (*decode)(uint32_t), uint32_t start, int step, double limit)
{
    uint32_t sum = start;
    while (fabs(decode(sum)) < limit) {
        sum = (uint32_t)((int32_t)sum + step);
    }
    /* Neither side of the boundary is within float reach of the limit. */
    assert_true(fabs(decode(sum)) - limit > 1e-5 * limit);
    assert_true(limit - fabs(decode((uint32_t)((int32_t)sum - step))) > 1e-5 * limit);
    return sum;
}

static double accel_of_sum(uint32_t sum)
{
    return ref_accel(sum, 4);
}

#define REF_SUM 8300u
static double gyro_of_sum(uint32_t sum)
{
    return ref_gyro(sum, REF_SUM, 4);
}

/* The range test: a chip axis at 0.97 of +-1.7 g, a gyro at 0.97 of +-150 deg/s. */
static void test_saturation_at_range(void **state)
{
    (void)state;
    sensor_frontend_t fe = frontend_default();
    const uint32_t accel_high = first_reaching(accel_of_sum, 8275, 1, LIMIT_ACCEL_D);
    const uint32_t accel_low = first_reaching(accel_of_sum, 8275, -1, LIMIT_ACCEL_D);
    const uint32_t gyro_high = first_reaching(gyro_of_sum, REF_SUM, 1, LIMIT_GYRO_D);
    const uint32_t gyro_low = first_reaching(gyro_of_sum, REF_SUM, -1, LIMIT_GYRO_D);
    const struct {
        int channel;
        uint32_t sum;
        uint32_t expected;
    } cases[] = {
        {SENSOR_CHANNEL_ACC_A_Z, accel_high, SENSOR_FRONTEND_ACCEL_SATURATED},
        {SENSOR_CHANNEL_ACC_A_Z, accel_high - 1, 0},
        {SENSOR_CHANNEL_ACC_B_X2, accel_low, SENSOR_FRONTEND_ACCEL_SATURATED},
        {SENSOR_CHANNEL_ACC_B_X2, accel_low + 1, 0},
        {SENSOR_CHANNEL_GYRO_X, gyro_high, SENSOR_FRONTEND_GYRO_SATURATED},
        {SENSOR_CHANNEL_GYRO_X, gyro_high - 1, 0},
        {SENSOR_CHANNEL_GYRO_Y, gyro_low, SENSOR_FRONTEND_GYRO_SATURATED},
        {SENSOR_CHANNEL_GYRO_Y, gyro_low + 1, 0},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        uint32_t sums[SENSOR_CHANNEL_COUNT];
        sensor_frontend_reset(&fe);
        live_frame(sums, N_DEFAULT, 0);
        sums[SENSOR_CHANNEL_GYRO_REF_X] = REF_SUM;
        sums[SENSOR_CHANNEL_GYRO_REF_Y] = REF_SUM;
        sums[SENSOR_CHANNEL_GYRO_Y] = REF_SUM;
        sums[cases[i].channel] = cases[i].sum;
        estimator_sample_t out;
        uint32_t status = convert(&fe, sums, &out);
        assert_int_equal(status, cases[i].expected);
        check_against_reference(&out, sums, N_DEFAULT, (int)i);
    }
}

/* --- channel faults --------------------------------------------------------------------- */

static void test_rail_stuck_channel_faults_and_recovers(void **state)
{
    (void)state;
    sensor_frontend_t fe = frontend_default();
    uint32_t sums[SENSOR_CHANNEL_COUNT];
    estimator_sample_t out;
    uint32_t status = 0, k = 0;
    /* Accelerometer B z at the low rail, jittering (so not constant): stuck after WINDOW
     * samples at the rail, saturated before. */
    for (; k < WINDOW; k++) {
        live_frame(sums, N_DEFAULT, k);
        sums[SENSOR_CHANNEL_ACC_B_Z] = k % 3u;
        status = convert(&fe, sums, &out);
        assert_true(out.sensor_flags & ESTIMATOR_FLAG_ACCEL_SATURATED);
        if (k + 1 < WINDOW) {
            assert_int_equal(status, SENSOR_FRONTEND_ACCEL_SATURATED);
        }
    }
    assert_int_equal(status, SENSOR_FRONTEND_CHANNEL_FAULT(SENSOR_CHANNEL_ACC_B_Z) |
                                 SENSOR_FRONTEND_ACCEL_FAULT | SENSOR_FRONTEND_ACCEL_SATURATED);
    assert_int_equal(out.sensor_flags, ESTIMATOR_FLAG_ACCEL_SATURATED);
    /* Back: the first live frame clears it. */
    live_frame(sums, N_DEFAULT, k++);
    status = convert(&fe, sums, &out);
    assert_int_equal(status, 0);
    assert_int_equal(out.sensor_flags, 0);
    check_against_reference(&out, sums, N_DEFAULT, (int)k);

    /* A gyro rate channel at the high rail: once stuck, its axis reads the fault rate. */
    for (uint32_t j = 0; j < WINDOW; j++, k++) {
        live_frame(sums, N_DEFAULT, k);
        sums[SENSOR_CHANNEL_GYRO_Y] = 4 * 4095 - j % 2u;
        status = convert(&fe, sums, &out);
    }
    assert_int_equal(status, SENSOR_FRONTEND_CHANNEL_FAULT(SENSOR_CHANNEL_GYRO_Y) |
                                 SENSOR_FRONTEND_GYRO_FAULT);
    assert_int_equal(out.sensor_flags,
                     ESTIMATOR_FLAG_GYRO_SATURATED | ESTIMATOR_INPUT_GYRO_Y_UNUSABLE);
    assert_true(out.gyro_radps.y == FAULT_RATE_F);
    double x = ref_gyro(sums[SENSOR_CHANNEL_GYRO_X], sums[SENSOR_CHANNEL_GYRO_REF_X], 4);
    CHECK_CLOSE(out.gyro_radps.x, x, gyro_tol(x), 0);
    live_frame(sums, N_DEFAULT, k);
    assert_int_equal(convert(&fe, sums, &out), 0);
    check_against_reference(&out, sums, N_DEFAULT, (int)k);
}

/* An open input that reads one exact value: no ADC noise, so not a real signal. */
static void test_constant_channel_faults_and_recovers(void **state)
{
    (void)state;
    sensor_frontend_t fe = frontend_default();
    uint32_t sums[SENSOR_CHANNEL_COUNT];
    estimator_sample_t out;
    uint32_t status = 0, k = 0;
    /* The first frame sets the value; repeats 1..WINDOW-1 are tolerated, repeat WINDOW is not. */
    for (; k <= WINDOW; k++) {
        live_frame(sums, N_DEFAULT, k);
        sums[SENSOR_CHANNEL_GYRO_Z] = 4 * 2100;
        status = convert(&fe, sums, &out);
        if (k < WINDOW) {
            assert_int_equal(status, 0);
            check_against_reference(&out, sums, N_DEFAULT, (int)k);
        }
    }
    assert_int_equal(status, SENSOR_FRONTEND_CHANNEL_FAULT(SENSOR_CHANNEL_GYRO_Z) |
                                 SENSOR_FRONTEND_GYRO_FAULT);
    assert_true(out.gyro_radps.z == FAULT_RATE_F);
    assert_int_equal(out.sensor_flags,
                     ESTIMATOR_FLAG_GYRO_SATURATED | ESTIMATOR_INPUT_GYRO_Z_UNUSABLE);
    /* Still constant: still faulted. */
    live_frame(sums, N_DEFAULT, k++);
    sums[SENSOR_CHANNEL_GYRO_Z] = 4 * 2100;
    assert_int_equal(convert(&fe, sums, &out) & SENSOR_FRONTEND_CHANNEL_FAULTS,
                     SENSOR_FRONTEND_CHANNEL_FAULT(SENSOR_CHANNEL_GYRO_Z));
    /* One count of change is a live channel again. */
    live_frame(sums, N_DEFAULT, k++);
    sums[SENSOR_CHANNEL_GYRO_Z] = 4 * 2100 + 1;
    assert_int_equal(convert(&fe, sums, &out), 0);
    check_against_reference(&out, sums, N_DEFAULT, (int)k);

    /* An accelerometer without a redundant partner: the point is unusable. */
    for (uint32_t j = 0; j <= WINDOW; j++, k++) {
        live_frame(sums, N_DEFAULT, k);
        sums[SENSOR_CHANNEL_ACC_A_Y] = 4 * 2500;
        status = convert(&fe, sums, &out);
    }
    assert_int_equal(status, SENSOR_FRONTEND_CHANNEL_FAULT(SENSOR_CHANNEL_ACC_A_Y) |
                                 SENSOR_FRONTEND_ACCEL_FAULT);
    assert_int_equal(out.sensor_flags, ESTIMATOR_FLAG_ACCEL_SATURATED);
    /* The value itself stays the (finite) decode. */
    double y = ref_accel(4 * 2500, 4);
    CHECK_CLOSE(out.accel_a_mps2.y, y, accel_tol(y), 0);

    /* reset forgets the history: the same constant needs a whole window again. */
    sensor_frontend_reset(&fe);
    live_frame(sums, N_DEFAULT, k);
    sums[SENSOR_CHANNEL_ACC_A_Y] = 4 * 2500;
    assert_int_equal(convert(&fe, sums, &out), 0);
}

static void test_constant_and_rail_windows_are_separate(void **state)
{
    (void)state;
    sensor_frontend_config_t config;
    sensor_frontend_config_default(&config);
    config.rail_window_samples = 5;
    config.constant_window_samples = 20;
    sensor_frontend_t fe;
    assert_int_equal(sensor_frontend_init(&fe, &config), SENSOR_FRONTEND_OK);
    uint32_t sums[SENSOR_CHANNEL_COUNT];
    estimator_sample_t out;
    uint32_t status = 0;
    /* Constant mid-scale: the constant window applies. */
    for (uint32_t k = 0; k <= 20; k++) {
        live_frame(sums, N_DEFAULT, k);
        sums[SENSOR_CHANNEL_ACC_B_Y] = 4 * 1900;
        status = convert(&fe, sums, &out);
        assert_int_equal((status & SENSOR_FRONTEND_CHANNEL_FAULTS) != 0, k == 20);
    }
    /* A change breaks a run of repeats even while the other condition (a rail) holds. */
    sensor_frontend_config_t long_rail = config;
    long_rail.rail_window_samples = 1000;
    assert_int_equal(sensor_frontend_init(&fe, &long_rail), SENSOR_FRONTEND_OK);
    for (uint32_t k = 0; k <= 40; k++) {
        /* 0, 18 repeats, 1, 0, then repeat 20 only at k = 40. */
        live_frame(sums, N_DEFAULT, k);
        sums[SENSOR_CHANNEL_ACC_B_Y] = k == 19 ? 1 : 0;
        status = convert(&fe, sums, &out);
        assert_int_equal((status & SENSOR_FRONTEND_CHANNEL_FAULTS) != 0, k == 40);
    }
    assert_int_equal(sensor_frontend_init(&fe, &config), SENSOR_FRONTEND_OK);
    /* At the rail and constant: the shorter rail window wins. */
    sensor_frontend_reset(&fe);
    for (uint32_t k = 0; k < 5; k++) {
        live_frame(sums, N_DEFAULT, k);
        sums[SENSOR_CHANNEL_ACC_B_Y] = 0;
        status = convert(&fe, sums, &out);
        assert_int_equal((status & SENSOR_FRONTEND_CHANNEL_FAULTS) != 0, k == 4);
    }
}

static void test_ref_at_zero_never_divides(void **state)
{
    (void)state;
    sensor_frontend_t fe = frontend_default();
    uint32_t sums[SENSOR_CHANNEL_COUNT];
    estimator_sample_t out;
    /* REF x at 0 from the first frame: faulted at once, no window. */
    for (uint32_t k = 0; k < 3; k++) {
        live_frame(sums, N_DEFAULT, k);
        sums[SENSOR_CHANNEL_GYRO_REF_X] = 0;
        uint32_t status = convert(&fe, sums, &out);
        assert_int_equal(status, SENSOR_FRONTEND_CHANNEL_FAULT(SENSOR_CHANNEL_GYRO_REF_X) |
                                     SENSOR_FRONTEND_GYRO_FAULT | SENSOR_FRONTEND_REF_IMPLAUSIBLE);
        assert_int_equal(out.sensor_flags,
                         ESTIMATOR_FLAG_GYRO_SATURATED | ESTIMATOR_INPUT_GYRO_X_UNUSABLE);
        assert_true(out.gyro_radps.x == FAULT_RATE_F);
        double y = ref_gyro(sums[SENSOR_CHANNEL_GYRO_Y], sums[SENSOR_CHANNEL_GYRO_REF_Y], 4);
        double z = ref_gyro(sums[SENSOR_CHANNEL_GYRO_Z], sums[SENSOR_CHANNEL_GYRO_REF_Z], 4);
        CHECK_CLOSE(out.gyro_radps.y, y, gyro_tol(y), (int)k);
        CHECK_CLOSE(out.gyro_radps.z, z, gyro_tol(z), (int)k);
    }
    /* Every REF at 0 and every rate at 0: all three axes unusable, nothing non-finite. */
    live_frame(sums, N_DEFAULT, 3);
    for (int i = 0; i < 3; i++) {
        sums[SENSOR_CHANNEL_GYRO_X + i] = 0;
        sums[SENSOR_CHANNEL_GYRO_REF_X + i] = 0;
    }
    convert(&fe, sums, &out);
    assert_true(out.gyro_radps.x == FAULT_RATE_F && out.gyro_radps.y == FAULT_RATE_F &&
                out.gyro_radps.z == FAULT_RATE_F);
    /* REF back: decoded again on that frame. */
    live_frame(sums, N_DEFAULT, 4);
    assert_int_equal(convert(&fe, sums, &out), 0);
    check_against_reference(&out, sums, N_DEFAULT, 4);
}

/* REF plausible within 2.5 V +-10%: sums N (V / k - 1/2), k = 3.3 / 4096 / (2/3) V per code,
 * i.e. 7445.27 .. 9100.22 for N = 4: 7446 .. 9100 are plausible. */
static void test_ref_window(void **state)
{
    (void)state;
    sensor_frontend_t fe = frontend_default();
    const double k = 3.3 / 4096.0 / (2.0 / 3.0);
    const double low = 4.0 * (2.25 / k - 0.5), high = 4.0 * (2.75 / k - 0.5);
    assert_int_equal((uint32_t)ceil(low), 7446);
    assert_int_equal((uint32_t)floor(high), 9100);
    const struct {
        uint32_t ref;
        bool plausible;
    } cases[] = {{7445, false}, {7446, true},   {9100, true},
                 {9101, false}, {16380, false}, {8275, true}};
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        uint32_t sums[SENSOR_CHANNEL_COUNT];
        live_frame(sums, N_DEFAULT, (uint32_t)i);
        sums[SENSOR_CHANNEL_GYRO_REF_Z] = cases[i].ref;
        sums[SENSOR_CHANNEL_GYRO_Z] = cases[i].ref - 40;
        estimator_sample_t out;
        uint32_t status = convert(&fe, sums, &out);
        if (cases[i].plausible) {
            assert_int_equal(status, 0);
            check_against_reference(&out, sums, N_DEFAULT, (int)i);
        } else {
            assert_int_equal(status, SENSOR_FRONTEND_CHANNEL_FAULT(SENSOR_CHANNEL_GYRO_REF_Z) |
                                         SENSOR_FRONTEND_GYRO_FAULT |
                                         SENSOR_FRONTEND_REF_IMPLAUSIBLE);
            assert_true(out.gyro_radps.z == FAULT_RATE_F);
        }
    }
}

/* With cross-axis alignment terms an unusable gyro axis spoils every output axis that reads
 * it, and only those. */
static void test_unusable_gyro_axis_spreads_through_alignment(void **state)
{
    (void)state;
    sensor_frontend_config_t config;
    sensor_frontend_config_default(&config);
    config.gyro.alignment[1][0] = 0.02f; /* out y reads sensor x */
    sensor_frontend_t fe;
    assert_int_equal(sensor_frontend_init(&fe, &config), SENSOR_FRONTEND_OK);
    uint32_t sums[SENSOR_CHANNEL_COUNT];
    live_frame(sums, N_DEFAULT, 0);
    sums[SENSOR_CHANNEL_GYRO_REF_X] = 20;
    estimator_sample_t out;
    uint32_t status = convert(&fe, sums, &out);
    assert_true(status & SENSOR_FRONTEND_GYRO_FAULT);
    assert_true(out.gyro_radps.x == FAULT_RATE_F);
    assert_true(out.gyro_radps.y == FAULT_RATE_F);
    double z = ref_gyro(sums[SENSOR_CHANNEL_GYRO_Z], sums[SENSOR_CHANNEL_GYRO_REF_Z], 4);
    CHECK_CLOSE(out.gyro_radps.z, z, gyro_tol(z), 0);
    /* A fault on sensor y leaves out x alone (row x does not read y). */
    live_frame(sums, N_DEFAULT, 1);
    sums[SENSOR_CHANNEL_GYRO_REF_Y] = 20;
    convert(&fe, sums, &out);
    double x = ref_gyro(sums[SENSOR_CHANNEL_GYRO_X], sums[SENSOR_CHANNEL_GYRO_REF_X], 4);
    CHECK_CLOSE(out.gyro_radps.x, x, gyro_tol(x), 1);
    assert_true(out.gyro_radps.y == FAULT_RATE_F);
}

/* --- configuration ---------------------------------------------------------------------- */

typedef void (*mutation_t)(sensor_frontend_config_t *c);

#define MUTATION(name, body)                      \
    static void name(sensor_frontend_config_t *c) \
    {                                             \
        body;                                     \
    }

MUTATION(vref_nan, c->adc_vref_v = NAN)
MUTATION(alignment_inf, c->accel_b.alignment[2][1] = INFINITY)
MUTATION(gyro_offset_nan, c->gyro.offset_radps[1] = NAN)
MUTATION(accel_scale_nan, c->accel_a.scale[3] = NAN)
MUTATION(oversample_zero, c->oversample = 0)
MUTATION(oversample_65, c->oversample = 65)
MUTATION(map_duplicate, c->channel_map[13] = 0)
MUTATION(map_out_of_range, c->channel_map[5] = 14)
MUTATION(vref_zero, c->adc_vref_v = 0.0f)
MUTATION(divider_negative, c->gyro_divider = -2.0f / 3.0f)
MUTATION(sensitivity_zero, c->accel_v_per_g = 0.0f)
MUTATION(gyro_sensitivity_negative, c->gyro_v_per_dps = -12.5e-3f)
MUTATION(ref_tolerance_zero, c->gyro_ref_tolerance = 0.0f)
MUTATION(ref_tolerance_one, c->gyro_ref_tolerance = 1.0f)
MUTATION(accel_zero_off_scale, c->accel_zero_v = 5.0f) /* 3.33 V at a 3.3 V ADC */
MUTATION(ref_off_scale, c->gyro_ref_v = 5.5f)
MUTATION(ref_window_empty, c->gyro_ref_tolerance = 1e-6f; c->oversample = 1)
MUTATION(scale_zero, c->accel_b.scale[1] = 0.0f)
MUTATION(gyro_scale_zero, c->gyro.scale[2] = -0.0f)
MUTATION(offset_beyond_range, c->accel_a.offset_mps2[0] = 17.0f)
MUTATION(gyro_offset_beyond_range, c->gyro.offset_radps[0] = -2.7f)
MUTATION(alignment_singular, c->gyro.alignment[2][0] = 0.0f; c->gyro.alignment[2][1] = 1.0f;
         c->gyro.alignment[2][2] = 0.0f)
MUTATION(alignment_zero_row, c->accel_a.alignment[0][0] = 0.0f)
MUTATION(fraction_zero, c->saturation_fraction = 0.0f)
MUTATION(fraction_above_one, c->saturation_fraction = 1.01f)
MUTATION(margin_half_scale, c->rail_margin_codes = 2048)
MUTATION(rail_window_zero, c->rail_window_samples = 0)
MUTATION(constant_window_zero, c->constant_window_samples = 0)
MUTATION(constant_window_huge, c->constant_window_samples = 65536)
MUTATION(decode_huge_scale, c->accel_b.scale[2] = 1e5f)
MUTATION(decode_tiny_sensitivity, c->gyro_v_per_dps = 1e-9f)
MUTATION(decode_huge_alignment, c->accel_a.alignment[1][1] = 1e6f)

static void test_config_errors(void **state)
{
    (void)state;
    const struct {
        mutation_t mutate;
        sensor_frontend_error_t expected;
    } cases[] = {
        {vref_nan, SENSOR_FRONTEND_ERROR_NOT_FINITE},
        {alignment_inf, SENSOR_FRONTEND_ERROR_NOT_FINITE},
        {gyro_offset_nan, SENSOR_FRONTEND_ERROR_NOT_FINITE},
        {accel_scale_nan, SENSOR_FRONTEND_ERROR_NOT_FINITE},
        {oversample_zero, SENSOR_FRONTEND_ERROR_OVERSAMPLE},
        {oversample_65, SENSOR_FRONTEND_ERROR_OVERSAMPLE},
        {map_duplicate, SENSOR_FRONTEND_ERROR_CHANNEL_MAP},
        {map_out_of_range, SENSOR_FRONTEND_ERROR_CHANNEL_MAP},
        {vref_zero, SENSOR_FRONTEND_ERROR_SENSOR},
        {divider_negative, SENSOR_FRONTEND_ERROR_SENSOR},
        {sensitivity_zero, SENSOR_FRONTEND_ERROR_SENSOR},
        {gyro_sensitivity_negative, SENSOR_FRONTEND_ERROR_SENSOR},
        {ref_tolerance_zero, SENSOR_FRONTEND_ERROR_SENSOR},
        {ref_tolerance_one, SENSOR_FRONTEND_ERROR_SENSOR},
        {accel_zero_off_scale, SENSOR_FRONTEND_ERROR_SENSOR},
        {ref_off_scale, SENSOR_FRONTEND_ERROR_SENSOR},
        {ref_window_empty, SENSOR_FRONTEND_ERROR_SENSOR},
        {scale_zero, SENSOR_FRONTEND_ERROR_CALIBRATION},
        {gyro_scale_zero, SENSOR_FRONTEND_ERROR_CALIBRATION},
        {offset_beyond_range, SENSOR_FRONTEND_ERROR_CALIBRATION},
        {gyro_offset_beyond_range, SENSOR_FRONTEND_ERROR_CALIBRATION},
        {alignment_singular, SENSOR_FRONTEND_ERROR_CALIBRATION},
        {alignment_zero_row, SENSOR_FRONTEND_ERROR_CALIBRATION},
        {fraction_zero, SENSOR_FRONTEND_ERROR_DETECTION},
        {fraction_above_one, SENSOR_FRONTEND_ERROR_DETECTION},
        {margin_half_scale, SENSOR_FRONTEND_ERROR_DETECTION},
        {rail_window_zero, SENSOR_FRONTEND_ERROR_DETECTION},
        {constant_window_zero, SENSOR_FRONTEND_ERROR_DETECTION},
        {constant_window_huge, SENSOR_FRONTEND_ERROR_DETECTION},
        {decode_huge_scale, SENSOR_FRONTEND_ERROR_DECODE_RANGE},
        {decode_tiny_sensitivity, SENSOR_FRONTEND_ERROR_DECODE_RANGE},
        {decode_huge_alignment, SENSOR_FRONTEND_ERROR_DECODE_RANGE},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        sensor_frontend_config_t config;
        sensor_frontend_config_default(&config);
        cases[i].mutate(&config);
        sensor_frontend_error_t error = sensor_frontend_config_validate(&config);
        if (error != cases[i].expected) {
            fail_msg("case %zu: error %d (%s), expected %d", i, (int)error,
                     sensor_frontend_error_string(error), (int)cases[i].expected);
        }
        /* A failed init leaves the state refusing to convert. */
        sensor_frontend_t fe = frontend_default();
        assert_int_equal(sensor_frontend_init(&fe, &config), cases[i].expected);
        uint32_t sums[SENSOR_CHANNEL_COUNT];
        live_frame(sums, N_DEFAULT, 0);
        estimator_sample_t out;
        assert_int_equal(convert(&fe, sums, &out), SENSOR_FRONTEND_NOT_READY);
        assert_int_equal(out.sensor_flags, ALL_UNUSABLE);
    }
    /* The bounds themselves are valid. */
    sensor_frontend_config_t config;
    sensor_frontend_config_default(&config);
    config.oversample = 64;
    config.rail_margin_codes = 0;
    config.rail_window_samples = 1;
    config.constant_window_samples = 65535;
    config.saturation_fraction = 1.0f;
    config.accel_a.offset_mps2[0] = 1.7f * 9.81f;
    assert_int_equal(sensor_frontend_config_validate(&config), SENSOR_FRONTEND_OK);
}

static void test_null_arguments(void **state)
{
    (void)state;
    sensor_frontend_config_t config;
    sensor_frontend_config_default(&config);
    sensor_frontend_t fe;
    assert_int_equal(sensor_frontend_config_validate(NULL), SENSOR_FRONTEND_ERROR_NULL);
    assert_int_equal(sensor_frontend_init(NULL, &config), SENSOR_FRONTEND_ERROR_NULL);
    assert_int_equal(sensor_frontend_init(&fe, NULL), SENSOR_FRONTEND_ERROR_NULL);
    assert_int_equal(sensor_frontend_init(&fe, &config), SENSOR_FRONTEND_OK);
    uint32_t sums[SENSOR_CHANNEL_COUNT];
    live_frame(sums, N_DEFAULT, 0);
    estimator_sample_t out;
    assert_int_equal(sensor_frontend_convert(&fe, sums, NULL), SENSOR_FRONTEND_NOT_READY);
    assert_int_equal(sensor_frontend_convert(NULL, sums, NULL), SENSOR_FRONTEND_NOT_READY);
    assert_int_equal(sensor_frontend_convert(NULL, sums, &out), SENSOR_FRONTEND_NOT_READY);
    assert_sample_finite(&out);
    assert_true(out.gyro_radps.x == FAULT_RATE_F);
    assert_int_equal(sensor_frontend_convert(&fe, NULL, &out), SENSOR_FRONTEND_NOT_READY);
    assert_sample_finite(&out);
    assert_int_equal(out.sensor_flags, ALL_UNUSABLE);
}

/* --- with the estimator ----------------------------------------------------------------- */

/* Sum of N codes of an accelerometer reading f (m/s^2), the inverse of ref_accel rounded. */
static uint32_t accel_sum(double f, uint32_t n)
{
    double volts = 2.5 + f / 9.81;
    return (uint32_t)lround((double)n * (volts * (2.0 / 3.0) / 3.3 * 4096.0 - 0.5));
}

/* The front end's fault outputs as the estimator sees them: flags, the gate, never NaN.
 * The arm hangs (theta = 0: both points read [0, 0, +g]), elbow at 90 deg. */
static void test_estimator_consumes_fault_outputs(void **state)
{
    (void)state;
    sensor_frontend_t fe = frontend_default();
    estimator_config_t config;
    estimator_config_default(&config);
    static estimator_t estimator;
    assert_int_equal(estimator_init(&estimator, &config), ESTIMATOR_OK);
    uint32_t flags_seen = 0, flags_during_ref_fault = ~0u, flags_during_accel_fault = ~0u;
    for (uint32_t k = 0; k < 600; k++) {
        uint32_t sums[SENSOR_CHANNEL_COUNT];
        live_frame(sums, N_DEFAULT, k);
        for (int p = 0; p < 2; p++) {
            sums[4 * p + 0] = accel_sum(0.0, 4) + k % 2u;
            sums[4 * p + 1] = accel_sum(0.0, 4) + (k + 1) % 2u;
            sums[4 * p + 2] = accel_sum(9.81, 4) + k % 2u;
            sums[4 * p + 3] = accel_sum(0.0, 4) + (k + 1) % 2u;
        }
        for (int i = 0; i < 3; i++) {
            sums[SENSOR_CHANNEL_GYRO_X + i] = sums[SENSOR_CHANNEL_GYRO_REF_X + i] + k % 2u;
        }
        if (k >= 200 && k < 300) {
            sums[SENSOR_CHANNEL_GYRO_REF_X] = 0;
        }
        if (k >= 400 && k < 500) {
            sums[SENSOR_CHANNEL_ACC_A_Y] = 0;
        }
        estimator_sample_t sample;
        convert(&fe, sums, &sample);
        sample.dt_s = 1e-3f;
        sample.wrist_m = (vec3_t){0.27f, 0.0f, -0.30f};
        sample.hand = QUAT_IDENTITY;
        estimator_output_t posture;
        uint32_t flags = estimator_update(&estimator, &sample, &posture);
        for (int i = 0; i < 7; i++) {
            assert_true(isfinite(posture.theta_rad[i]));
        }
        assert_true(vec_finite(posture.gyro_bias_radps));
        assert_true(isfinite(posture.qs.w) && isfinite(posture.qs.x) && isfinite(posture.qs.y) &&
                    isfinite(posture.qs.z));
        assert_false(flags & ESTIMATOR_FLAG_INPUT_REJECTED);
        flags_seen |= flags;
        if (k >= 210 && k < 300) {
            flags_during_ref_fault &= flags;
        }
        if (k >= 410 && k < 500) {
            flags_during_accel_fault &= flags;
        }
    }
    assert_true(flags_seen & (ESTIMATOR_FLAG_INITIALISING | ESTIMATOR_FLAG_TRACKING));
    assert_true(flags_during_ref_fault & ESTIMATOR_FLAG_GYRO_SATURATED);
    assert_true(flags_during_accel_fault & ESTIMATOR_FLAG_ACCEL_SATURATED);
    assert_true(flags_during_accel_fault & ESTIMATOR_FLAG_GYRO_ONLY);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_default_config_is_valid),
        cmocka_unit_test(test_decode_known_counts),
        cmocka_unit_test(test_golden_vectors_match_simulator_decode),
        cmocka_unit_test(test_redundant_x_is_averaged),
        cmocka_unit_test(test_redundant_x_survives_one_faulted_chip),
        cmocka_unit_test(test_custom_calibration),
        cmocka_unit_test(test_saturation_is_judged_before_alignment),
        cmocka_unit_test(test_channel_map_permutation),
        cmocka_unit_test(test_oversample_range),
        cmocka_unit_test(test_invalid_counts_are_clamped),
        cmocka_unit_test(test_saturation_at_count_rails),
        cmocka_unit_test(test_saturation_at_range),
        cmocka_unit_test(test_rail_stuck_channel_faults_and_recovers),
        cmocka_unit_test(test_constant_channel_faults_and_recovers),
        cmocka_unit_test(test_constant_and_rail_windows_are_separate),
        cmocka_unit_test(test_ref_at_zero_never_divides),
        cmocka_unit_test(test_ref_window),
        cmocka_unit_test(test_unusable_gyro_axis_spreads_through_alignment),
        cmocka_unit_test(test_config_errors),
        cmocka_unit_test(test_null_arguments),
        cmocka_unit_test(test_estimator_consumes_fault_outputs),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
