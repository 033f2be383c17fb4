/* Posture outputs (eqs 40-41): Q_e = qy(theta4), Q_w = (Q_s * Q_e)^-1 * Q_H, and the seven
 * joint angles, continuous through the zxz singular postures theta2 = 0 and theta6 = 0. */
#ifndef ARMPOSE_POSTURE_H
#define ARMPOSE_POSTURE_H

#include <stdbool.h>

#include "armpose/quaternion.h"

typedef struct {
    quat_t qs;
    quat_t qe;
    quat_t qw;
    float theta_rad[7];
    bool gimbal_shoulder; /* theta2 near 0 or pi: only theta1 + theta3 (or -) is defined */
    bool gimbal_wrist;    /* theta6 likewise */
} posture_t;

/* previous == NULL starts on the default branches. gimbal_sine flags a singular posture when
 * |sin(theta2)| (|sin(theta6)|) falls below it. */
void posture_compute(posture_t *posture, quat_t qs, float elbow_sine, quat_t hand,
                     const posture_t *previous, float gimbal_sine);
/* previous may be posture itself. */

#endif
