/* Posture outputs of posture.c, arm_kinematics.c (eq 12-13, 40) and euler_zxz.c's T^-1 in
 * fixed point. Joint angles are unwrapped for continuity, so they are kept in Q5.26
 * (+-32 rad, five turns); an angle that would leave +-FX_POSTURE_ANGLE_LIMIT is brought
 * back by whole turns instead of saturating (a human arm never gets there). */
#ifndef ARMPOSE_FIXED_POSTURE_H
#define ARMPOSE_FIXED_POSTURE_H

#include <stdbool.h>
#include <stdint.h>

#include "armpose/fixed/fixed_point.h"

#define FX_POSTURE_ANGLE_FRAC 26
/* 8 pi in Q5.26 (25.1 rad, four turns), leaving one more turn (31.4 rad) below the
 * format's 32: the next sample's candidate, within half a turn of an angle at the limit,
 * still fits before it is brought back. */
#define FX_POSTURE_ANGLE_LIMIT ((int32_t)1686629713)

typedef struct {
    fx_length_t upper_arm;         /* Q4.27 */
    fx_length_t forearm;           /* Q4.27 */
    int64_t reach_offset;          /* lu^2 + lf^2 in Q8.54 (|w|^2's format from Q4.27) */
    fx_scaled_t inverse_two_lu_lf; /* 1 / (2 lu lf), 1/m^2 */
} fx_arm_geometry_t;

/* Configuration time; lengths in m, positive and below 4 m. */
void fx_arm_geometry_init(fx_arm_geometry_t *arm, float upper_arm_m, float forearm_m);
/* sin(theta4) by eq 12 in Q1.30, clipped to [-1, 1]; *out_of_reach tells whether it was. */
fx_unit_t fx_arm_elbow_sine(const fx_arm_geometry_t *arm, fx_vec3_t wrist, bool *out_of_reach);
/* w0' = [lf cos t4, 0, -lu - lf sin t4] in Q4.27. */
fx_vec3_t fx_arm_wrist_in_upper_arm(const fx_arm_geometry_t *arm, fx_unit_t elbow_sine);
/* Q_e = qy(theta4) from sin(theta4), theta4 on the arcsine branch. */
fx_quat_t fx_arm_elbow_quat_from_sine(fx_unit_t elbow_sine);

/* T^-1 of euler_zxz.c: angles and previous in Q5.26; previous == NULL takes the default
 * branch. Returns true at gimbal lock. */
bool fx_zxz_from_quat(fx_quat_t q, const int32_t previous[3], int32_t angles[3]);

typedef struct {
    fx_quat_t qs;
    fx_quat_t qe;
    fx_quat_t qw;
    int32_t theta[7]; /* Q5.26 rad */
    bool gimbal_shoulder;
    bool gimbal_wrist;
} fx_posture_t;

/* posture_compute of posture.c; previous may be posture itself or NULL. */
void fx_posture_compute(fx_posture_t *posture, fx_quat_t qs, fx_unit_t elbow_sine, fx_quat_t hand,
                        const fx_posture_t *previous, fx_unit_t gimbal_sine);

#endif
