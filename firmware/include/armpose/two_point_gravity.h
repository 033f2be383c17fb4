/* Gravity from two accelerometers on the upper arm (eq 5 in its corrected form):
 * with a fixed shoulder centre the dynamic part of a point's specific force is linear in its
 * position p (alpha x p + omega x (omega x p)), so weights w_A + w_B = 1 chosen from the
 * points' distances along the humeral axis (d = -z), w_A = d_B / (d_B - d_A) and
 * w_B = -d_A / (d_B - d_A), cancel it along the axis. What they leave is the dynamic part at
 * the lever p_r = w_A p_A + w_B p_B, the points' common offset from the axis (zero for
 * points on it), compensated from the rate and angular acceleration. */
#ifndef ARMPOSE_TWO_POINT_GRAVITY_H
#define ARMPOSE_TWO_POINT_GRAVITY_H

#include <stdbool.h>

#include "armpose/check_result.h"
#include "armpose/quaternion.h"

typedef struct {
    float weight_a;
    float weight_b;
    vec3_t lever_m; /* p_r, upper-arm axes; z exactly 0 */
} two_point_gravity_t;

/* Positions in upper-arm axes. False when their distances along the axis coincide (the
 * dynamic part is then not separable). */
ARMPOSE_CHECK_RESULT
bool two_point_gravity_init(two_point_gravity_t *gravity, vec3_t accel_a_m, vec3_t accel_b_m);
/* R(Q)^T [0, 0, +g] plus the dynamic part at the lever, from the specific forces at A and
 * B, in the axes they are measured in. */
vec3_t two_point_gravity(const two_point_gravity_t *gravity, vec3_t accel_a, vec3_t accel_b);
/* The dynamic part at a lever p: alpha x p + omega x (omega x p), all in one frame. */
vec3_t two_point_lever_acceleration(vec3_t lever_m, vec3_t rate_radps, vec3_t accel_radps2);

#endif
