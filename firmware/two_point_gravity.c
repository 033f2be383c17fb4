#include "armpose/two_point_gravity.h"

bool two_point_gravity_init(two_point_gravity_t *gravity, vec3_t accel_a_m, vec3_t accel_b_m)
{
    float distance_a = -accel_a_m.z, distance_b = -accel_b_m.z;
    float span = distance_b - distance_a;
    if (!(span != 0.0f)) {
        return false;
    }
    gravity->weight_a = distance_b / span;
    gravity->weight_b = -distance_a / span;
    /* Along the axis the weighted sum is zero by construction; set so, not left to
     * rounding. */
    gravity->lever_m =
        (vec3_t){gravity->weight_a * accel_a_m.x + gravity->weight_b * accel_b_m.x,
                 gravity->weight_a * accel_a_m.y + gravity->weight_b * accel_b_m.y, 0.0f};
    return true;
}

vec3_t two_point_gravity(const two_point_gravity_t *gravity, vec3_t accel_a, vec3_t accel_b)
{
    return vec3_add(vec3_scale(accel_a, gravity->weight_a), vec3_scale(accel_b, gravity->weight_b));
}

vec3_t two_point_lever_acceleration(vec3_t lever_m, vec3_t rate_radps, vec3_t accel_radps2)
{
    return vec3_add(vec3_cross(accel_radps2, lever_m),
                    vec3_cross(rate_radps, vec3_cross(rate_radps, lever_m)));
}
