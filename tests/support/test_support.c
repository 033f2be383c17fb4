#include "test_support.h"

#include <math.h>
#include <stdio.h>

static uint64_t next(test_rng_t *rng)
{
    /* xorshift64*: deterministic across platforms, unlike rand(). */
    rng->state ^= rng->state >> 12;
    rng->state ^= rng->state << 25;
    rng->state ^= rng->state >> 27;
    return rng->state * 2685821657736338717ull;
}

float test_uniform(test_rng_t *rng, float lo, float hi)
{
    float unit = (float)(next(rng) >> 40) * (1.0f / 16777216.0f);
    return lo + (hi - lo) * unit;
}

vec3_t test_random_vec3(test_rng_t *rng, float lo, float hi)
{
    return (vec3_t){test_uniform(rng, lo, hi), test_uniform(rng, lo, hi),
                    test_uniform(rng, lo, hi)};
}

test_rng_t test_rng_seeded(uint64_t seed)
{
    /* splitmix64 scrambles the seed; its output is 0 for no input. */
    uint64_t z = seed + 0x9e3779b97f4a7c15ull;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    z ^= z >> 31;
    return (test_rng_t){z != 0 ? z : 0x9e3779b97f4a7c15ull};
}

vec3_t test_random_unit_vec3(test_rng_t *rng)
{
    /* Uniform on the sphere: uniform z and uniform azimuth. */
    float z = test_uniform(rng, -1.0f, 1.0f);
    float phi = test_uniform(rng, 0.0f, 6.28318530718f);
    float r = sqrtf(fmaxf(0.0f, 1.0f - z * z));
    return (vec3_t){r * cosf(phi), r * sinf(phi), z};
}

quat_t test_quat_axis_angle(vec3_t axis, double angle)
{
    double s = sin(0.5 * angle);
    return (quat_t){(float)cos(0.5 * angle), (float)(s * (double)axis.x),
                    (float)(s * (double)axis.y), (float)(s * (double)axis.z)};
}

double test_norm_d(vec3_t v)
{
    double x = (double)v.x, y = (double)v.y, z = (double)v.z;
    return sqrt(x * x + y * y + z * z);
}

quat_d quat_d_multiply(quat_d p, quat_d q)
{
    return (quat_d){p.w * q.w - p.x * q.x - p.y * q.y - p.z * q.z,
                    p.w * q.x + p.x * q.w + p.y * q.z - p.z * q.y,
                    p.w * q.y - p.x * q.z + p.y * q.w + p.z * q.x,
                    p.w * q.z + p.x * q.y - p.y * q.x + p.z * q.w};
}

quat_d quat_d_normalise(quat_d q)
{
    double n = sqrt(q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z);
    if (!(n > 0.0)) {
        return (quat_d){1.0, 0.0, 0.0, 0.0};
    }
    return (quat_d){q.w / n, q.x / n, q.y / n, q.z / n};
}

quat_d quat_d_from_rotation_vector(const double r[3])
{
    double angle = sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
    double s = angle > 0 ? sin(0.5 * angle) / angle : 0.5;
    return (quat_d){cos(0.5 * angle), r[0] * s, r[1] * s, r[2] * s};
}

quat_t test_random_quat(test_rng_t *rng)
{
    /* Shoemake's method: uniform on SO(3). */
    float u1 = test_uniform(rng, 0.0f, 1.0f);
    float u2 = test_uniform(rng, 0.0f, 6.28318530718f);
    float u3 = test_uniform(rng, 0.0f, 6.28318530718f);
    float a = sqrtf(1.0f - u1), b = sqrtf(u1);
    return (quat_t){a * sinf(u2), a * cosf(u2), b * sinf(u3), b * cosf(u3)};
}

void assert_near_impl(float actual, float expected, float tolerance, const char *what,
                      const char *file, int line)
{
    if (!(fabsf(actual - expected) <= tolerance)) {
        print_error("%s = %.9g, expected %.9g within %.3g (off by %.3g)\n", what, (double)actual,
                    (double)expected, (double)tolerance, (double)fabsf(actual - expected));
        _fail(file, line);
    }
}

void assert_same_rotation_impl(quat_t actual, quat_t expected, float tolerance, const char *file,
                               int line)
{
    float sign = quat_dot(actual, expected) < 0.0f ? -1.0f : 1.0f;
    float worst =
        fmaxf(fmaxf(fabsf(sign * actual.w - expected.w), fabsf(sign * actual.x - expected.x)),
              fmaxf(fabsf(sign * actual.y - expected.y), fabsf(sign * actual.z - expected.z)));
    if (!(worst <= tolerance)) {
        print_error(
            "quaternion [%.9g %.9g %.9g %.9g], expected [%.9g %.9g %.9g %.9g] within %.3g\n",
            (double)actual.w, (double)actual.x, (double)actual.y, (double)actual.z,
            (double)expected.w, (double)expected.x, (double)expected.y, (double)expected.z,
            (double)tolerance);
        _fail(file, line);
    }
}

void assert_quat_near_impl(quat_t actual, quat_t expected, float tolerance, const char *what,
                           const char *file, int line)
{
    float worst = fmaxf(fmaxf(fabsf(actual.w - expected.w), fabsf(actual.x - expected.x)),
                        fmaxf(fabsf(actual.y - expected.y), fabsf(actual.z - expected.z)));
    if (!(worst <= tolerance)) {
        print_error("%s = [%.9g %.9g %.9g %.9g], expected [%.9g %.9g %.9g %.9g] within %.3g "
                    "(off by %.3g)\n",
                    what, (double)actual.w, (double)actual.x, (double)actual.y, (double)actual.z,
                    (double)expected.w, (double)expected.x, (double)expected.y, (double)expected.z,
                    (double)tolerance, (double)worst);
        _fail(file, line);
    }
}

void test_fit_information_d(const double g[3], const double w0[3], double info[3][3])
{
    const double gravity_weight = 1.0 / 0.045, wrist_weight = 1.0 / 2e-4, damping = 1e-6;
    double wg2 = 4 * gravity_weight * gravity_weight, ww2 = 4 * wrist_weight * wrist_weight;
    double ng = g[0] * g[0] + g[1] * g[1] + g[2] * g[2];
    double nw = w0[0] * w0[0] + w0[1] * w0[1] + w0[2] * w0[2];
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            info[i][j] =
                wg2 * ((i == j ? ng : 0) - g[i] * g[j]) + ww2 * ((i == j ? nw : 0) - w0[i] * w0[j]);
        }
    }
    double trace_damping = damping * (info[0][0] + info[1][1] + info[2][2]) / 3;
    for (int i = 0; i < 3; i++) {
        info[i][i] += trace_damping;
    }
}
