#include "adc_encode.h"

#include <math.h>

test_resting_arm_t test_resting_arm(const float theta_rad[7])
{
    test_resting_arm_t arm = {.pose = arm_forward(theta_rad, 0.30f, 0.27f)};
    vec3_t gravity = quat_rotate_inverse(arm.pose.qs, (vec3_t){0.0f, 0.0f, 9.81f});
    arm.reading = (estimator_sample_t){
        .gyro_radps = {0.02f, -0.01f, 0.025f},
        .accel_a_mps2 = gravity,
        .accel_b_mps2 = gravity,
    };
    return arm;
}

#define VOLTS_PER_CODE (3.3 / 4096.0 / (2.0 / 3.0))

/* sum = N (m - 0.5) for the mean code m of `volts` (the front end adds the half code). */
static uint32_t sum_for(double volts, uint32_t n, uint32_t dither)
{
    double sum = (double)n * (volts / VOLTS_PER_CODE - 0.5);
    return (uint32_t)lround(sum) + dither;
}

static uint32_t accel_sum(float mps2, uint32_t n, uint32_t dither)
{
    return sum_for(2.5 + (double)mps2 / 9.81, n, dither);
}

static uint32_t gyro_sum(float radps, uint32_t n, uint32_t dither)
{
    double dps = (double)radps * 57.29577951308232;
    return sum_for(2.5 + dps * 12.5e-3, n, dither);
}

void test_adc_encode(const estimator_sample_t *sample, uint32_t oversample, uint32_t dither,
                     uint32_t sums[SENSOR_CHANNEL_COUNT])
{
    const vec3_t a = sample->accel_a_mps2;
    const vec3_t b = sample->accel_b_mps2;
    const vec3_t g = sample->gyro_radps;
    sums[SENSOR_CHANNEL_ACC_A_X] = accel_sum(a.x, oversample, dither);
    sums[SENSOR_CHANNEL_ACC_A_Y] = accel_sum(a.y, oversample, dither);
    sums[SENSOR_CHANNEL_ACC_A_Z] = accel_sum(a.z, oversample, dither);
    sums[SENSOR_CHANNEL_ACC_A_X2] = accel_sum(a.x, oversample, dither);
    sums[SENSOR_CHANNEL_ACC_B_X] = accel_sum(b.x, oversample, dither);
    sums[SENSOR_CHANNEL_ACC_B_Y] = accel_sum(b.y, oversample, dither);
    sums[SENSOR_CHANNEL_ACC_B_Z] = accel_sum(b.z, oversample, dither);
    sums[SENSOR_CHANNEL_ACC_B_X2] = accel_sum(b.x, oversample, dither);
    sums[SENSOR_CHANNEL_GYRO_X] = gyro_sum(g.x, oversample, dither);
    sums[SENSOR_CHANNEL_GYRO_Y] = gyro_sum(g.y, oversample, dither);
    sums[SENSOR_CHANNEL_GYRO_Z] = gyro_sum(g.z, oversample, dither);
    sums[SENSOR_CHANNEL_GYRO_REF_X] = sum_for(2.5, oversample, dither);
    sums[SENSOR_CHANNEL_GYRO_REF_Y] = sum_for(2.5, oversample, dither);
    sums[SENSOR_CHANNEL_GYRO_REF_Z] = sum_for(2.5, oversample, dither);
}
