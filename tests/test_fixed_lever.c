/* The fixed-point lever-arm compensation (armpose/fixed/fixed_lever.h) against its float
 * originals (angular_acceleration.c, two_point_gravity.c) and a double reference of the
 * same recursion and formula, each printing its measured worst error beside its bound. */
#include "test_support.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "armpose/angular_acceleration.h"
#include "armpose/fixed/fixed_lever.h"
#include "armpose/two_point_gravity.h"

#define PI 3.14159265358979323846

static const bool all_usable[3] = {true, true, true};

static fx_vec3_t rate_q(const double r[3])
{
    return (fx_vec3_t){fx_from_double(r[0], FX_RATE_FRAC), fx_from_double(r[1], FX_RATE_FRAC),
                       fx_from_double(r[2], FX_RATE_FRAC)};
}

static double component(fx_vec3_t v, int i, int frac)
{
    return fx_to_double(i == 0 ? v.x : i == 1 ? v.y : v.z, frac);
}

static void test_first_sample_primes(void **state)
{
    (void)state;
    fx_angular_acceleration_t obs;
    fx_angular_acceleration_init(&obs, 50.0f);
    const double r[3] = {1.0, -2.0, 3.0};
    fx_vec3_t measured = rate_q(r);
    fx_angular_acceleration_update(&obs, measured, all_usable, 1073742);
    assert_memory_equal(&obs.rate, &measured, sizeof measured);
    assert_int_equal(obs.acceleration.x | obs.acceleration.y | obs.acceleration.z, 0);
    /* A sample without a positive interval primes again. */
    fx_angular_acceleration_update(&obs, (fx_vec3_t){5, 6, 7}, all_usable, 0);
    assert_int_equal(obs.rate.x, 5);
    fx_angular_acceleration_update(&obs, (fx_vec3_t){8, 9, 10}, all_usable, -1);
    assert_int_equal(obs.rate.z, 10);
    fx_angular_acceleration_reset(&obs);
    assert_false(obs.primed);
}

/* The loop of angular_acceleration.c in double, on the dt the fixed build was given. */
typedef struct {
    double wn, rate[3], acceleration[3];
} reference_t;

static void reference_update(reference_t *ref, const double measured[3], const bool usable[3],
                             double dt)
{
    double wn_dt = fmin(ref->wn * dt, 1.0 / sqrt(2.0));
    double kw = sqrt(2.0) * wn_dt, ka = wn_dt * wn_dt / dt;
    for (int i = 0; i < 3; i++) {
        if (!usable[i]) {
            ref->acceleration[i] = 0.0;
            continue;
        }
        double predicted = ref->rate[i] + ref->acceleration[i] * dt;
        double innovation = measured[i] - predicted;
        ref->rate[i] = predicted + kw * innovation;
        ref->acceleration[i] += ka * innovation;
    }
}

/* Reaching-like rates (three sines per axis, to 15 rad/s and ~300 rad/s^2) with white noise,
 * dt of 1 ms with +-50 % jitter and 2 % gaps of 3-60 ms (the capped gains), an axis now and
 * then unusable, at the default 50 Hz and at the largest 200 Hz. Against double from the same
 * quantised inputs: measured worst 5.0e-8 rad/s and 3.6e-5 rad/s^2 (50 Hz), 8.4e-9 and
 * 2.2e-5 (200 Hz); float's angular_acceleration.c on the same samples 1.8e-6 and 5.6e-4,
 * 1.4e-6 and 1.2e-3. Bounds 1.5x the fixed figures. */
static void run_against_double(float bandwidth_hz, double rate_bound, double accel_bound)
{
    fx_angular_acceleration_t obs;
    fx_angular_acceleration_init(&obs, bandwidth_hz);
    angular_acceleration_t float_obs;
    angular_acceleration_init(&float_obs, bandwidth_hz);
    reference_t ref = {2.0 * PI * (double)bandwidth_hz, {0}, {0}};
    test_rng_t rng = test_rng_seeded(11);
    double t = 0.0, worst_rate = 0.0, worst_accel = 0.0, float_rate = 0.0, float_accel = 0.0;
    bool primed = false;
    for (int k = 0; k < 60000; k++) {
        double gap = test_uniform(&rng, 0.0f, 1.0f) < 0.02f ? test_uniform(&rng, 3e-3f, 60e-3f)
                                                            : test_uniform(&rng, 0.5e-3f, 1.5e-3f);
        fx_time_t dt = fx_from_double(gap, FX_TIME_FRAC);
        double dt_exact = fx_to_double(dt, FX_TIME_FRAC);
        t += dt_exact;
        double r[3];
        for (int i = 0; i < 3; i++) {
            r[i] = 8.0 * sin(2.0 * PI * 0.7 * t + i) + 5.0 * sin(2.0 * PI * 2.3 * t + 2 * i) +
                   2.0 * sin(2.0 * PI * 6.1 * t) + (double)test_uniform(&rng, -0.01f, 0.01f);
        }
        bool usable[3] = {true, true, true};
        if (k % 5000 > 4990) {
            usable[k % 3] = false;
        }
        fx_vec3_t measured = rate_q(r);
        double exact[3];
        for (int i = 0; i < 3; i++) {
            exact[i] = component(measured, i, FX_RATE_FRAC);
        }
        fx_angular_acceleration_update(&obs, measured, usable, dt);
        angular_acceleration_update(&float_obs,
                                    (vec3_t){(float)exact[0], (float)exact[1], (float)exact[2]},
                                    usable, (float)dt_exact);
        if (!primed) {
            for (int i = 0; i < 3; i++) {
                ref.rate[i] = exact[i];
                ref.acceleration[i] = 0.0;
            }
            primed = true;
            continue;
        }
        reference_update(&ref, exact, usable, dt_exact);
        if (k < 1000) {
            continue;
        }
        const float fr[3] = {float_obs.rate_radps.x, float_obs.rate_radps.y,
                             float_obs.rate_radps.z};
        const float fa[3] = {float_obs.acceleration_radps2.x, float_obs.acceleration_radps2.y,
                             float_obs.acceleration_radps2.z};
        for (int i = 0; i < 3; i++) {
            worst_rate = fmax(worst_rate, fabs(component(obs.rate, i, FX_RATE_FRAC) - ref.rate[i]));
            worst_accel =
                fmax(worst_accel, fabs(component(obs.acceleration, i, FX_ANGULAR_ACCEL_FRAC) -
                                       ref.acceleration[i]));
            float_rate = fmax(float_rate, fabs((double)fr[i] - ref.rate[i]));
            float_accel = fmax(float_accel, fabs((double)fa[i] - ref.acceleration[i]));
        }
    }
    printf("observer at %g Hz against double: rate %.2g rad/s, acceleration %.2g rad/s^2 "
           "(float: %.2g, %.2g; bounds %.2g, %.2g)\n",
           (double)bandwidth_hz, worst_rate, worst_accel, float_rate, float_accel, rate_bound,
           accel_bound);
    assert_true(worst_rate <= rate_bound);
    assert_true(worst_accel <= accel_bound);
}

static void test_observer_follows_double_at_50_hz(void **state)
{
    (void)state;
    run_against_double(50.0f, 7.5e-8, 5.4e-5);
}

static void test_observer_follows_double_at_200_hz(void **state)
{
    (void)state;
    run_against_double(200.0f, 1.3e-8, 3.3e-5);
}

/* A faulted axis holds its rate at zero acceleration, whatever it reads. */
static void test_unusable_axis_holds_its_rate(void **state)
{
    (void)state;
    fx_angular_acceleration_t obs;
    fx_angular_acceleration_init(&obs, 50.0f);
    for (int k = 0; k <= 200; k++) {
        double r = 10.0 * k * 1e-3;
        const double rates[3] = {r, r, r};
        fx_angular_acceleration_update(&obs, rate_q(rates), all_usable, 1073742);
    }
    assert_true(fabs(component(obs.acceleration, 1, FX_ANGULAR_ACCEL_FRAC) - 10.0) < 1e-3);
    const bool y_faulted[3] = {true, false, true};
    int32_t rate_y = obs.rate.y;
    for (int k = 0; k < 10; k++) {
        fx_angular_acceleration_update(&obs, (fx_vec3_t){0, INT32_MAX, 0}, y_faulted, 1073742);
    }
    assert_int_equal(obs.rate.y, rate_y);
    assert_int_equal(obs.acceleration.y, 0);
}

/* Inputs alternating at the loop's worst phase: at the rate limit (+-20 rad/s) nothing
 * clamps at either bandwidth, the acceleration within fixed_lever.h's 24,200 rad/s^2; at the
 * format's own +-32 rad/s and 50 Hz the acceleration stays within its 10,600 (the rate may
 * then overshoot its format, and saturate). */
static double alternating_peak(float bandwidth_hz, int32_t magnitude, int half_period)
{
    fx_angular_acceleration_t obs;
    fx_angular_acceleration_init(&obs, bandwidth_hz);
    double worst = 0.0;
    for (int k = 0; k < 4000; k++) {
        int32_t r = (k / half_period) % 2 == 0 ? magnitude : -magnitude;
        fx_angular_acceleration_update(&obs, (fx_vec3_t){r, r, r}, all_usable, 1073742);
        worst = fmax(worst, fabs(component(obs.acceleration, 0, FX_ANGULAR_ACCEL_FRAC)));
    }
    return worst;
}

static void test_largest_rates_stay_within_the_formats(void **state)
{
    (void)state;
    const int32_t limit = 20 << FX_RATE_FRAC;
    double at_50 = 0.0, at_200 = 0.0, full = 0.0;
#ifdef FX_COUNT_SATURATIONS
    uint32_t before = fx_saturations;
#endif
    for (int half = 1; half <= 6; half++) {
        at_50 = fmax(at_50, alternating_peak(50.0f, limit, half));
        at_200 = fmax(at_200, alternating_peak(200.0f, limit, half));
    }
#ifdef FX_COUNT_SATURATIONS
    assert_int_equal(fx_saturations, before);
#endif
    for (int half = 1; half <= 6; half++) {
        full = fmax(full, alternating_peak(50.0f, INT32_MAX, half));
    }
    printf("largest acceleration from +-20 rad/s inputs: %.0f rad/s^2 (50 Hz), %.0f (200 Hz); "
           "from +-32 rad/s at 50 Hz: %.0f\n",
           at_50, at_200, full);
    assert_true(at_200 < 24200.0);
    assert_true(full < 10600.0);
}

/* An acceleration at its rail carried over the longest gap the format holds: the prediction
 * leaves int32 far behind, the correction takes the coarse path, nothing overflows (UBSan),
 * and at the cap the rate is the measurement again within the coarse path's 2^11 LSB. */
static void test_rail_acceleration_over_a_long_gap(void **state)
{
    (void)state;
    fx_angular_acceleration_t obs;
    fx_angular_acceleration_init(&obs, 50.0f);
    fx_angular_acceleration_update(&obs, (fx_vec3_t){0, 0, 0}, all_usable, 1073742);
    obs.acceleration = (fx_vec3_t){INT32_MAX, INT32_MIN, INT32_MAX};
    obs.rate = (fx_vec3_t){INT32_MAX, INT32_MIN, 0};
    const fx_vec3_t measured = {INT32_MIN, INT32_MAX, 12345};
    fx_angular_acceleration_update(&obs, measured, all_usable, INT32_MAX);
    assert_true(obs.rate_gain == FX_ONE_UNIT);
    assert_true(llabs((long long)obs.rate.x - measured.x) <= 2048);
    assert_true(llabs((long long)obs.rate.y - measured.y) <= 2048);
    assert_true(llabs((long long)obs.rate.z - measured.z) <= 2048);
}

/* alpha x p + omega x (omega x p) against double from the same quantised values: rates to
 * 20 rad/s, accelerations to 2000 rad/s^2, levers to 0.3 m per axis. The final rounding's
 * 0.5 LSB plus omega x p's rounding at cross_frac (chosen for the format's largest rate,
 * 55 rad/s: Q25 for these levers, 3e-8 m/s) times omega: measured worst 5.1 LSB of Q8.23
 * (6e-7 m/s^2), where float's rounding of the same terms reaches 1,024 LSB. */
static void test_lever_acceleration_against_double(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(5);
    double worst_lsb = 0.0, worst_float = 0.0;
    for (int n = 0; n < 100000; n++) {
        double p[3], w[3], a[3];
        for (int i = 0; i < 3; i++) {
            p[i] = (double)test_uniform(&rng, -0.3f, 0.3f);
            w[i] = (double)test_uniform(&rng, -20.0f, 20.0f);
            a[i] = (double)test_uniform(&rng, -2000.0f, 2000.0f);
        }
        fx_lever_t lever;
        fx_lever_init(&lever, p[0], p[1], p[2]);
        fx_vec3_t wq = rate_q(w);
        fx_vec3_t aq = {fx_from_double(a[0], FX_ANGULAR_ACCEL_FRAC),
                        fx_from_double(a[1], FX_ANGULAR_ACCEL_FRAC),
                        fx_from_double(a[2], FX_ANGULAR_ACCEL_FRAC)};
        vec3_t pv, wv, av;
        double pe[3], we[3], ae[3];
        for (int i = 0; i < 3; i++) {
            pe[i] = component(lever.lever, i, FX_LENGTH_FRAC);
            we[i] = component(wq, i, FX_RATE_FRAC);
            ae[i] = component(aq, i, FX_ANGULAR_ACCEL_FRAC);
        }
        pv = (vec3_t){(float)pe[0], (float)pe[1], (float)pe[2]};
        wv = (vec3_t){(float)we[0], (float)we[1], (float)we[2]};
        av = (vec3_t){(float)ae[0], (float)ae[1], (float)ae[2]};
        const double c[3] = {we[1] * pe[2] - we[2] * pe[1], we[2] * pe[0] - we[0] * pe[2],
                             we[0] * pe[1] - we[1] * pe[0]};
        const double exact[3] = {
            ae[1] * pe[2] - ae[2] * pe[1] + we[1] * c[2] - we[2] * c[1],
            ae[2] * pe[0] - ae[0] * pe[2] + we[2] * c[0] - we[0] * c[2],
            ae[0] * pe[1] - ae[1] * pe[0] + we[0] * c[1] - we[1] * c[0],
        };
        int64_t out[3];
        fx_lever_acceleration(&lever, wq, aq, out);
        vec3_t f = two_point_lever_acceleration(pv, wv, av);
        const float fv[3] = {f.x, f.y, f.z};
        for (int i = 0; i < 3; i++) {
            worst_lsb = fmax(worst_lsb, fabs(ldexp((double)out[i], -FX_ACCEL_FRAC) - exact[i]) *
                                            ldexp(1.0, FX_ACCEL_FRAC));
            worst_float =
                fmax(worst_float, fabs((double)fv[i] - exact[i]) * ldexp(1.0, FX_ACCEL_FRAC));
        }
    }
    printf("lever acceleration against double: %.2f LSB of Q8.23 (float: %.1f LSB; bound 7.5)\n",
           worst_lsb, worst_float);
    assert_true(worst_lsb <= 7.5);
}

/* Every extreme of the formats at once on the largest lever a configuration can have: no
 * overflow (UBSan stops the test at one), and a result within the documented 2^44. */
static void test_lever_acceleration_at_the_formats_extremes(void **state)
{
    (void)state;
    const double levers[3][3] = {{4.79, 0.0, 0.0}, {-3.3, 3.3, 0.5}, {1e-8, 0.0, 0.0}};
    const int32_t extremes[3] = {INT32_MIN, INT32_MAX, -INT32_MAX};
    for (int l = 0; l < 3; l++) {
        fx_lever_t lever;
        fx_lever_init(&lever, levers[l][0], levers[l][1], levers[l][2]);
        assert_in_range(lever.cross_frac, 21, 52);
        for (int m = 0; m < 27 * 27; m++) {
            fx_vec3_t w = {extremes[m % 3], extremes[(m / 3) % 3], extremes[(m / 9) % 3]};
            fx_vec3_t a = {extremes[(m / 27) % 3], extremes[(m / 81) % 3], extremes[(m / 243) % 3]};
            int64_t out[3];
            fx_lever_acceleration(&lever, w, a, out);
            for (int i = 0; i < 3; i++) {
                assert_true(out[i] < ((int64_t)1 << 44) && out[i] > -((int64_t)1 << 44));
            }
        }
    }
    fx_lever_t none;
    fx_lever_init(&none, 0.0, 0.0, 0.0);
    assert_false(none.active);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_first_sample_primes),
        cmocka_unit_test(test_observer_follows_double_at_50_hz),
        cmocka_unit_test(test_observer_follows_double_at_200_hz),
        cmocka_unit_test(test_unusable_axis_holds_its_rate),
        cmocka_unit_test(test_largest_rates_stay_within_the_formats),
        cmocka_unit_test(test_rail_acceleration_over_a_long_gap),
        cmocka_unit_test(test_lever_acceleration_against_double),
        cmocka_unit_test(test_lever_acceleration_at_the_formats_extremes),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
