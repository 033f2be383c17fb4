#include "two_point_gravity.h"

bool two_point_gravity_init(two_point_gravity_t *gravity, float accel_a_m, float accel_b_m)
{
    float span = accel_b_m - accel_a_m;
    if (!(span != 0.0f)) {
        return false;
    }
    gravity->weight_a = accel_b_m / span;
    gravity->weight_b = -accel_a_m / span;
    return true;
}

vec3_t two_point_gravity(const two_point_gravity_t *gravity, vec3_t accel_a, vec3_t accel_b)
{
    return vec3_add(vec3_scale(accel_a, gravity->weight_a), vec3_scale(accel_b, gravity->weight_b));
}
