#include "armpose/arm_kinematics.h"

#include <math.h>

#include "armpose/euler_zxz.h"

arm_pose_t arm_forward(const float theta_rad[7], float upper_arm_m, float forearm_m)
{
    arm_pose_t pose;
    pose.qs = zxz_to_quat(&theta_rad[0]);
    pose.qe = arm_elbow_quat(theta_rad[3]);
    pose.qw = zxz_to_quat(&theta_rad[4]);
    pose.qh = quat_multiply(quat_multiply(pose.qs, pose.qe), pose.qw);
    pose.elbow_m = quat_rotate(pose.qs, (vec3_t){0.0f, 0.0f, -upper_arm_m});
    pose.wrist_m =
        quat_rotate(pose.qs, arm_wrist_in_upper_arm(sinf(theta_rad[3]), upper_arm_m, forearm_m));
    return pose;
}

float arm_elbow_sine(vec3_t wrist_m, float upper_arm_m, float forearm_m, bool *out_of_reach)
{
    float s = (vec3_dot(wrist_m, wrist_m) - upper_arm_m * upper_arm_m - forearm_m * forearm_m) /
              (2.0f * upper_arm_m * forearm_m);
    *out_of_reach = !(fabsf(s) <= 1.0f);
    if (s > 1.0f) {
        return 1.0f;
    }
    if (s < -1.0f) {
        return -1.0f;
    }
    return s;
}

vec3_t arm_wrist_in_upper_arm(float elbow_sine, float upper_arm_m, float forearm_m)
{
    float cosine = sqrtf(fmaxf(0.0f, 1.0f - elbow_sine * elbow_sine));
    return (vec3_t){forearm_m * cosine, 0.0f, -upper_arm_m - forearm_m * elbow_sine};
}

quat_t arm_elbow_quat(float theta4_rad)
{
    return (quat_t){cosf(0.5f * theta4_rad), 0.0f, sinf(0.5f * theta4_rad), 0.0f};
}

quat_t arm_elbow_quat_from_sine(float elbow_sine)
{
    float cosine = sqrtf(fmaxf(0.0f, 1.0f - elbow_sine * elbow_sine));
    /* cos(t/2) >= cos(pi/4) on |t| <= pi/2: the division is safe. */
    float half_cosine = sqrtf(0.5f * (1.0f + cosine));
    return (quat_t){half_cosine, 0.0f, 0.5f * elbow_sine / half_cosine, 0.0f};
}
