/* Arm kinematics (eqs 1-3, 12-17, 40): shoulder zxz, elbow theta4 (0 = right angle,
 * pi/2 = full extension), wrist zxz; shoulder centre at the base origin, z up. */
#ifndef ARMPOSE_ARM_KINEMATICS_H
#define ARMPOSE_ARM_KINEMATICS_H

#include <stdbool.h>

#include "armpose/quaternion.h"

typedef struct {
    quat_t qs; /* upper arm in base */
    quat_t qe; /* forearm in upper arm */
    quat_t qw; /* hand in forearm */
    quat_t qh; /* hand in base, qs * qe * qw */
    vec3_t elbow_m;
    vec3_t wrist_m;
} arm_pose_t;

/* Forward kinematics of the seven joint angles. */
arm_pose_t arm_forward(const float theta_rad[7], float upper_arm_m, float forearm_m);

/* sin(theta4) by eq 12, |w|^2 = lu^2 + lf^2 + 2 lu lf sin(theta4), clipped to [-1, 1];
 * *out_of_reach tells whether it was clipped. */
float arm_elbow_sine(vec3_t wrist_m, float upper_arm_m, float forearm_m, bool *out_of_reach);

/* w0' of eq 13, the wrist in upper-arm axes: [lf cos t4, 0, -lu - lf sin t4]. It equals
 * Q_t w0 Q_t* of eqs 14-15 and needs no trigonometry: cos t4 >= 0 on the arcsine branch. */
vec3_t arm_wrist_in_upper_arm(float elbow_sine, float upper_arm_m, float forearm_m);

/* Q_e = T([pi/2, theta4, -pi/2]) = qy(theta4) (eq 40). */
quat_t arm_elbow_quat(float theta4_rad);
/* The same from sin(theta4) on the arcsine branch, by half-angle formulas: what the 1 kHz
 * step has in hand, without the trigonometry. */
quat_t arm_elbow_quat_from_sine(float elbow_sine);

#endif
