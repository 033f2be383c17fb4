/* Gravity from two accelerometers on the humeral axis (eq 5, corrected per DESIGN.md 2.3):
 * g = (L_A f_B - L_B f_A) / (L_A - L_B) with L = -d. With a fixed shoulder the dynamic part
 * of the specific force grows linearly along the axis, so this weighting cancels it. */
#ifndef ARMPOSE_TWO_POINT_GRAVITY_H
#define ARMPOSE_TWO_POINT_GRAVITY_H

#include <stdbool.h>

#include "quaternion.h"

typedef struct {
    float weight_a;
    float weight_b;
} two_point_gravity_t;

/* False when the distances coincide (the dynamic part is then not separable). */
bool two_point_gravity_init(two_point_gravity_t *gravity, float accel_a_m, float accel_b_m);
/* R(Q_s)^T [0, 0, +g] in upper-arm axes, from the specific forces at A and B. */
vec3_t two_point_gravity(const two_point_gravity_t *gravity, vec3_t accel_a, vec3_t accel_b);

#endif
