/* The reference board's ADC seen from the other side: SI readings to the count sums the
 * front end decodes (sensor_frontend_config_default: N conversions, 3.3 V ADC, 2:3 dividers,
 * nominal ADXL203 and ADXRS150), for tests that need frames rather than samples. */
#ifndef ARMPOSE_ADC_ENCODE_H
#define ARMPOSE_ADC_ENCODE_H

#include <stdint.h>

#include "armpose/arm_kinematics.h"
#include "armpose/estimator.h"
#include "armpose/sensor_frontend.h"

/* A resting arm at the given joint angles on the reference geometry (0.30 m, 0.27 m): the
 * robot's pose and what the board's sensors read (R^T [0, 0, g] at both points,
 * docs/method.md, and a constant gyro bias). */
typedef struct {
    arm_pose_t pose;
    estimator_sample_t reading;
} test_resting_arm_t;

test_resting_arm_t test_resting_arm(const float theta_rad[7]);

/* Count sums for the sample's accelerometer and gyro readings (rounded to the nearest sum),
 * plus `dither` (0 or 1) on every channel so a steady input is not a stuck channel. */
void test_adc_encode(const estimator_sample_t *sample, uint32_t oversample, uint32_t dither,
                     uint32_t sums[SENSOR_CHANNEL_COUNT]);

#endif
