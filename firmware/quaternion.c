#include "armpose/quaternion.h"

#include <math.h>

vec3_t vec3_add(vec3_t a, vec3_t b)
{
    return (vec3_t){a.x + b.x, a.y + b.y, a.z + b.z};
}

vec3_t vec3_sub(vec3_t a, vec3_t b)
{
    return (vec3_t){a.x - b.x, a.y - b.y, a.z - b.z};
}

vec3_t vec3_scale(vec3_t a, float s)
{
    return (vec3_t){a.x * s, a.y * s, a.z * s};
}

float vec3_dot(vec3_t a, vec3_t b)
{
    return a.x * b.x + a.y * b.y + a.z * b.z;
}

vec3_t vec3_cross(vec3_t a, vec3_t b)
{
    return (vec3_t){a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}

float vec3_norm(vec3_t a)
{
    return sqrtf(vec3_dot(a, a));
}

quat_t quat_multiply(quat_t p, quat_t q)
{
    return (quat_t){
        p.w * q.w - p.x * q.x - p.y * q.y - p.z * q.z,
        p.w * q.x + p.x * q.w + p.y * q.z - p.z * q.y,
        p.w * q.y - p.x * q.z + p.y * q.w + p.z * q.x,
        p.w * q.z + p.x * q.y - p.y * q.x + p.z * q.w,
    };
}

quat_t quat_conjugate(quat_t q)
{
    return (quat_t){q.w, -q.x, -q.y, -q.z};
}

float quat_dot(quat_t p, quat_t q)
{
    return p.w * q.w + p.x * q.x + p.y * q.y + p.z * q.z;
}

float quat_norm(quat_t q)
{
    return sqrtf(quat_dot(q, q));
}

quat_t quat_normalise(quat_t q)
{
    float n = quat_norm(q);
    if (!(n > 0.0f)) {
        return QUAT_IDENTITY;
    }
    float inv = 1.0f / n;
    return (quat_t){q.w * inv, q.x * inv, q.y * inv, q.z * inv};
}

/* R(q) v = v + 2 w (u x v) + 2 u x (u x v) with u the vector part: 18 multiplies. */
vec3_t quat_rotate(quat_t q, vec3_t v)
{
    vec3_t u = {q.x, q.y, q.z};
    vec3_t t = vec3_scale(vec3_cross(u, v), 2.0f);
    return vec3_add(vec3_add(v, vec3_scale(t, q.w)), vec3_cross(u, t));
}

vec3_t quat_rotate_inverse(quat_t q, vec3_t v)
{
    return quat_rotate(quat_conjugate(q), v);
}

quat_t quat_from_rotation_vector(vec3_t r)
{
    float angle = vec3_norm(r);
    float half = 0.5f * angle;
    float scale, cosine;
    if (half < 0.025f) {
        /* Series to h^4: the next terms (h^6/720, h^6/5040) are below 4e-13, so this is
         * exact in float, and it is what a 1 kHz step at up to 50 rad/s takes instead of
         * sinf and cosf. The quotient sin(h)/angle would also lose digits near 0. */
        float h2 = half * half;
        cosine = 1.0f - h2 * (0.5f - h2 * (1.0f / 24.0f));
        scale = 0.5f - h2 * ((1.0f / 12.0f) - h2 * (1.0f / 240.0f));
    } else {
        cosine = cosf(half);
        scale = sinf(half) / angle;
    }
    return (quat_t){cosine, r.x * scale, r.y * scale, r.z * scale};
}

void quat_to_matrix(quat_t q, float m[3][3])
{
    float xx = q.x * q.x, yy = q.y * q.y, zz = q.z * q.z;
    float xy = q.x * q.y, xz = q.x * q.z, yz = q.y * q.z;
    float wx = q.w * q.x, wy = q.w * q.y, wz = q.w * q.z;
    m[0][0] = 1.0f - 2.0f * (yy + zz);
    m[0][1] = 2.0f * (xy - wz);
    m[0][2] = 2.0f * (xz + wy);
    m[1][0] = 2.0f * (xy + wz);
    m[1][1] = 1.0f - 2.0f * (xx + zz);
    m[1][2] = 2.0f * (yz - wx);
    m[2][0] = 2.0f * (xz - wy);
    m[2][1] = 2.0f * (yz + wx);
    m[2][2] = 1.0f - 2.0f * (xx + yy);
}

float quat_angle_between(quat_t p, quat_t q)
{
    quat_t d = quat_multiply(quat_conjugate(p), q);
    float vector = sqrtf(d.x * d.x + d.y * d.y + d.z * d.z);
    return 2.0f * atan2f(vector, fabsf(d.w));
}
