/* The zxz Euler operator T of eq 11 and its inverse (docs/method.md). */
#ifndef ARMPOSE_EULER_ZXZ_H
#define ARMPOSE_EULER_ZXZ_H

#include <stdbool.h>

#include "armpose/quaternion.h"

/* Below this |sin(l2/2)| (or |cos(l2/2)|) only l1 + l3 (or l1 - l3) is defined. */
#define ZXZ_GIMBAL_EPSILON 1e-4f

/* T(l) = qz(l1) * qx(l2) * qz(l3). */
quat_t zxz_to_quat(const float angles[3]);

/* Inverse of T for a unit q. With previous == NULL the default branch l2 in [0, pi] and l1, l3
 * in (-pi, pi]; otherwise the branch (l1, l2, l3) or (l1 + pi, -l2, l3 + pi), shifted by
 * multiples of 2 pi, closest to previous, so a continuous motion gives continuous angles.
 * At gimbal lock l1 is held at previous[0] (0 without one). Returns true at gimbal lock. */
bool zxz_from_quat(quat_t q, const float previous[3], float angles[3]);

#endif
