#include "resting_arm.h"

#include "arm_kinematics.h"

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
