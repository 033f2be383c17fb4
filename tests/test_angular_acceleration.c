/* The angular acceleration observer (angular_acceleration.h): it tracks a ramp exactly (a
 * type-2 loop), follows reaching-speed motion with a small, predictable lag, and its noise
 * is the stationary variance of the linear loop it is, computed here in double. */
#include "test_support.h"

#include <math.h>
#include <stdio.h>

#include "armpose/angular_acceleration.h"

#define DT 1e-3f
#define BANDWIDTH_HZ 50.0f
#define PI 3.14159265358979323846

static const bool all_usable[3] = {true, true, true};

static void test_first_sample_primes(void **state)
{
    (void)state;
    angular_acceleration_t obs;
    angular_acceleration_init(&obs, BANDWIDTH_HZ);
    angular_acceleration_update(&obs, (vec3_t){1.0f, -2.0f, 3.0f}, all_usable, DT);
    assert_vec3_near(obs.rate_radps, ((vec3_t){1.0f, -2.0f, 3.0f}), 0.0f);
    assert_vec3_near(obs.acceleration_radps2, ((vec3_t){0.0f, 0.0f, 0.0f}), 0.0f);
    /* A sample without a usable interval primes again rather than divide by it. */
    angular_acceleration_update(&obs, (vec3_t){4.0f, 5.0f, 6.0f}, all_usable, 0.0f);
    assert_vec3_near(obs.rate_radps, ((vec3_t){4.0f, 5.0f, 6.0f}), 0.0f);
    angular_acceleration_update(&obs, (vec3_t){4.0f, 5.0f, 6.0f}, all_usable, NAN);
    assert_vec3_near(obs.acceleration_radps2, ((vec3_t){0.0f, 0.0f, 0.0f}), 0.0f);
}

/* A constant angular acceleration: after the transient (time constant 1/wn = 3.2 ms) the
 * estimate is the acceleration, to float rounding of the rate's growing sum. */
static void test_ramp_is_tracked_exactly(void **state)
{
    (void)state;
    angular_acceleration_t obs;
    angular_acceleration_init(&obs, BANDWIDTH_HZ);
    const vec3_t alpha = {20.0f, -35.0f, 5.0f};
    for (int k = 0; k <= 200; k++) {
        float t = (float)k * DT;
        angular_acceleration_update(&obs, vec3_scale(alpha, t), all_usable, DT);
    }
    assert_vec3_near(obs.acceleration_radps2, alpha, 2e-3f);
    assert_vec3_near(obs.rate_radps, vec3_scale(alpha, 0.2f), 1e-5f);
}

/* A 1 Hz swing of 3 rad/s (alpha 18.8 rad/s^2), the pace of a reach: the loop lags by about
 * 2 zeta / wn = 4.5 ms, an error of w * 4.5 ms = 2.8 % of the amplitude. Measured 0.47 rad/s^2
 * (2.5 %); held within [0.3, 0.8] so that a slower or a broken loop both show. */
static void test_reaching_motion_is_followed(void **state)
{
    (void)state;
    angular_acceleration_t obs;
    angular_acceleration_init(&obs, BANDWIDTH_HZ);
    const double w = 2.0 * PI, amplitude = 3.0;
    float worst = 0.0f;
    for (int k = 0; k <= 3000; k++) {
        double t = (double)k * (double)DT;
        float rate = (float)(amplitude * sin(w * t));
        angular_acceleration_update(&obs, (vec3_t){rate, 0.0f, 0.0f}, all_usable, DT);
        if (k >= 1000) {
            float truth = (float)(amplitude * w * cos(w * t));
            worst = fmaxf(worst, fabsf(obs.acceleration_radps2.x - truth));
        }
    }
    printf("worst error on a 1 Hz swing %.3f rad/s^2\n", (double)worst);
    assert_in_range((long)(worst * 1000.0f), 300, 800);
}

/* White gyro noise of the reference board after the filter inversion (7e-3 rad/s per
 * sample, here uniform with that deviation): the estimate's variance is the stationary
 * covariance of the loop x+ = A x + b n, solved in double; 2e5 samples estimate it within
 * ~2 %, held to 6 %. It is 0.85 rad/s^2: 0.034 m/s^2 on a 4 cm lever, of the order of the
 * gravity noise (0.045 m/s^2), the price of following a reach within 3 %. */
static void test_noise_is_the_loops_stationary_variance(void **state)
{
    (void)state;
    const double sigma = 7e-3;
    const double wn_dt = 2.0 * PI * (double)BANDWIDTH_HZ * (double)DT;
    const double kw = sqrt(2.0) * wn_dt, ka = wn_dt * wn_dt / (double)DT, dt = (double)DT;
    /* State (w, a): predict [1 dt; 0 1], correct by [kw; ka] (n - w_predicted). */
    const double a[2][2] = {{1.0 - kw, dt * (1.0 - kw)}, {-ka, 1.0 - ka * dt}};
    const double b[2] = {kw, ka};
    double p[2][2] = {{0.0, 0.0}, {0.0, 0.0}};
    for (int i = 0; i < 20000; i++) {
        double ap[2][2], next[2][2];
        for (int r = 0; r < 2; r++) {
            for (int c = 0; c < 2; c++) {
                ap[r][c] = a[r][0] * p[0][c] + a[r][1] * p[1][c];
            }
        }
        for (int r = 0; r < 2; r++) {
            for (int c = 0; c < 2; c++) {
                next[r][c] = ap[r][0] * a[c][0] + ap[r][1] * a[c][1] + b[r] * b[c] * sigma * sigma;
            }
        }
        for (int r = 0; r < 2; r++) {
            for (int c = 0; c < 2; c++) {
                p[r][c] = next[r][c];
            }
        }
    }
    const double expected = sqrt(p[1][1]);

    angular_acceleration_t obs;
    angular_acceleration_init(&obs, BANDWIDTH_HZ);
    test_rng_t rng = test_rng_seeded(7);
    const float half_width = (float)(sigma * sqrt(3.0));
    double sum_sq = 0.0;
    const int settle = 1000, samples = 200000;
    for (int k = 0; k < settle + samples; k++) {
        vec3_t noise = {test_uniform(&rng, -half_width, half_width), 0.0f, 0.0f};
        angular_acceleration_update(&obs, noise, all_usable, DT);
        if (k >= settle) {
            sum_sq += (double)obs.acceleration_radps2.x * (double)obs.acceleration_radps2.x;
        }
    }
    const double measured = sqrt(sum_sq / samples);
    assert_true(fabs(measured / expected - 1.0) < 0.06);
    /* What the lever arm then sees at 4 cm: a few mm/s^2, far below the gravity noise. */
    printf("alpha noise %.3f rad/s^2 (loop %.3f)\n", measured, expected);
}

static void test_unusable_axis_holds_its_rate(void **state)
{
    (void)state;
    angular_acceleration_t obs;
    angular_acceleration_init(&obs, BANDWIDTH_HZ);
    for (int k = 0; k <= 200; k++) {
        float rate = 10.0f * (float)k * DT;
        angular_acceleration_update(&obs, (vec3_t){rate, rate, rate}, all_usable, DT);
    }
    const bool y_faulted[3] = {true, false, true};
    float rate_y = obs.rate_radps.y;
    for (int k = 0; k < 10; k++) {
        angular_acceleration_update(&obs, (vec3_t){0.0f, 1e6f, 0.0f}, y_faulted, DT);
    }
    /* The faulted axis holds its rate, whatever it reads; the others go on. */
    assert_near(obs.rate_radps.y, rate_y, 0.0f);
    assert_near(obs.acceleration_radps2.y, 0.0f, 0.0f);
}

/* Long intervals (rejected samples carried, up to the 0.1 s restart gap) keep the loop
 * stable: the gains stop growing at wn dt = 1/sqrt(2). */
static void test_long_intervals_stay_stable(void **state)
{
    (void)state;
    angular_acceleration_t obs;
    angular_acceleration_init(&obs, BANDWIDTH_HZ);
    test_rng_t rng = test_rng_seeded(3);
    for (int k = 0; k < 2000; k++) {
        float dt = k % 2 == 0 ? 0.1f : 0.013f;
        vec3_t rate = test_random_vec3(&rng, -3.0f, 3.0f);
        angular_acceleration_update(&obs, rate, all_usable, dt);
        /* A rate jump of 6 rad/s over 13 ms at most: below 1e3 rad/s^2 by far. */
        assert_true(fabsf(obs.acceleration_radps2.x) < 1e3f);
        assert_true(fabsf(obs.rate_radps.y) < 10.0f);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_first_sample_primes),
        cmocka_unit_test(test_ramp_is_tracked_exactly),
        cmocka_unit_test(test_reaching_motion_is_followed),
        cmocka_unit_test(test_noise_is_the_loops_stationary_variance),
        cmocka_unit_test(test_unusable_axis_holds_its_rate),
        cmocka_unit_test(test_long_intervals_stay_stable),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
