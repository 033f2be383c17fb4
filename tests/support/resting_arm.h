/* An arm at rest in the reference geometry (l_u 0.30 m, l_f 0.27 m): the sample both
 * builds' estimator tests start from. */
#ifndef ARMPOSE_RESTING_ARM_H
#define ARMPOSE_RESTING_ARM_H

#include "armpose/estimator_types.h"

#define RESTING_DEG 0.01745329251994329577f

/* The posture and gyro bias of resting_sample's default use. */
extern const float resting_theta[7];
extern const vec3_t resting_bias;

/* A sensor at rest reads R^T [0, 0, +g] (docs/method.md); the gyros read resting_bias;
 * dt 1 ms. */
estimator_sample_t resting_sample(const float theta[7]);

/* The same arm with the board turned on it by mount (the readings in board axes; the gyro
 * bias is the sensor's, in board axes too) and the shoulder centre at shoulder_m in the
 * robot frame. resting_mount and resting_shoulder are a plausible pair. */
estimator_sample_t resting_sample_mounted(const float theta[7], quat_t mount, vec3_t shoulder_m);
extern const quat_t resting_mount;
extern const vec3_t resting_shoulder;
/* The default configuration told that pair. */
void resting_mounted_config(estimator_config_t *config);

/* Changes that spoil a sample so that both builds must reject it: non-finite values, an
 * acceleration beyond 20 g or a rate beyond 20 rad/s, a hand quaternion off unit length, a
 * wrist at the origin, out of reach, far away or jumping, a dt that is zero, negative, not
 * a number or shorter than ESTIMATOR_MIN_DT_S. */
typedef void (*sample_change_t)(estimator_sample_t *s);
#define REJECTED_SAMPLE_CHANGES 17
extern const sample_change_t rejected_sample_changes[REJECTED_SAMPLE_CHANGES];

#endif
