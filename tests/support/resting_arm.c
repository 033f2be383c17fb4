#include "resting_arm.h"

#include <math.h>

#include "armpose/arm_kinematics.h"

const float resting_theta[7] = {20.0f * RESTING_DEG, 45.0f * RESTING_DEG, 10.0f * RESTING_DEG,
                                5.0f * RESTING_DEG,  10.0f * RESTING_DEG, 40.0f * RESTING_DEG,
                                -10.0f * RESTING_DEG};
const vec3_t resting_bias = {0.02f, -0.01f, 0.025f};

estimator_sample_t resting_sample(const float theta[7])
{
    arm_pose_t pose = arm_forward(theta, 0.30f, 0.27f);
    vec3_t gravity = quat_rotate_inverse(pose.qs, (vec3_t){0.0f, 0.0f, 9.81f});
    return (estimator_sample_t){
        .dt_s = 1e-3f,
        .gyro_radps = resting_bias,
        .accel_a_mps2 = gravity,
        .accel_b_mps2 = gravity,
        .wrist_m = pose.wrist_m,
        .hand = pose.qh,
    };
}

estimator_sample_t resting_sample_mounted(const float theta[7], quat_t mount, vec3_t shoulder_m)
{
    estimator_sample_t s = resting_sample(theta);
    s.accel_a_mps2 = quat_rotate_inverse(mount, s.accel_a_mps2);
    s.accel_b_mps2 = quat_rotate_inverse(mount, s.accel_b_mps2);
    s.wrist_m = vec3_add(s.wrist_m, shoulder_m);
    return s;
}

/* 15 deg about the humerus (z), then 8 deg about x and 3 deg about y: a band strapped by
 * hand. */
const quat_t resting_mount = {0.9884525f, 0.0657275f, 0.0349917f, 0.1319740f};
const vec3_t resting_shoulder = {0.05f, -0.03f, 0.08f};

void resting_mounted_config(estimator_config_t *config)
{
    estimator_config_default(config);
    config->mount = resting_mount;
    config->shoulder_m = resting_shoulder;
}

static void nan_gyro(estimator_sample_t *s)
{
    s->gyro_radps.y = NAN;
}
static void infinite_accel(estimator_sample_t *s)
{
    s->accel_b_mps2.z = INFINITY;
}
static void nan_wrist(estimator_sample_t *s)
{
    s->wrist_m.x = NAN;
}
static void nan_hand(estimator_sample_t *s)
{
    s->hand.z = NAN;
}
static void huge_accel(estimator_sample_t *s)
{
    s->accel_a_mps2.x = 21.0f * 9.81f;
}
static void huge_rate(estimator_sample_t *s)
{
    s->gyro_radps.z = 20.5f;
}
static void long_hand(estimator_sample_t *s)
{
    s->hand.w *= 1.2f;
    s->hand.x *= 1.2f;
    s->hand.y *= 1.2f;
    s->hand.z *= 1.2f;
}
static void zero_hand(estimator_sample_t *s)
{
    s->hand = (quat_t){0.0f, 0.0f, 0.0f, 0.0f};
}
static void wrist_at_origin(estimator_sample_t *s)
{
    s->wrist_m = (vec3_t){0.0f, 0.0f, 0.0f};
}
static void zero_dt(estimator_sample_t *s)
{
    s->dt_s = 0.0f;
}
static void negative_dt(estimator_sample_t *s)
{
    s->dt_s = -1e-3f;
}
static void nan_dt(estimator_sample_t *s)
{
    s->dt_s = NAN;
}
/* Positive but below ESTIMATOR_MIN_DT_S: the filter inversion's gain would run away. */
static void tiny_dt(estimator_sample_t *s)
{
    s->dt_s = 1e-10f;
}
static void short_dt(estimator_sample_t *s)
{
    s->dt_s = 1e-7f;
}
/* 0.7 m from the shoulder: 0.13 m beyond the 0.57 m arm, past the 0.05 m margin. */
static void wrist_out_of_reach(estimator_sample_t *s)
{
    s->wrist_m = vec3_scale(s->wrist_m, 0.7f / vec3_norm(s->wrist_m));
}
static void wrist_far_away(estimator_sample_t *s)
{
    s->wrist_m.x = 4.5e18f;
}
/* Within reach, but 3 cm in 1 ms: 30 m/s, beyond the 10 m/s bound. */
static void wrist_jump(estimator_sample_t *s)
{
    s->wrist_m.z += 0.03f;
}

const sample_change_t rejected_sample_changes[REJECTED_SAMPLE_CHANGES] = {
    nan_gyro,  infinite_accel, nan_wrist,          nan_hand,       huge_accel,  huge_rate,
    long_hand, zero_hand,      wrist_at_origin,    zero_dt,        negative_dt, nan_dt,
    tiny_dt,   short_dt,       wrist_out_of_reach, wrist_far_away, wrist_jump};
