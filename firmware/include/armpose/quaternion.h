/* Hamilton quaternions, scalar first, and 3-vectors in float.
 * R(p*q) = R(p) R(q); quat_rotate(q, v) = R(q) v is the active rotation q v q*. */
#ifndef ARMPOSE_QUATERNION_H
#define ARMPOSE_QUATERNION_H

typedef struct {
    float x, y, z;
} vec3_t;

typedef struct {
    float w, x, y, z;
} quat_t;

#define QUAT_IDENTITY ((quat_t){1.0f, 0.0f, 0.0f, 0.0f})

vec3_t vec3_add(vec3_t a, vec3_t b);
vec3_t vec3_sub(vec3_t a, vec3_t b);
vec3_t vec3_scale(vec3_t a, float s);
float vec3_dot(vec3_t a, vec3_t b);
vec3_t vec3_cross(vec3_t a, vec3_t b);
float vec3_norm(vec3_t a);

quat_t quat_multiply(quat_t p, quat_t q);
quat_t quat_conjugate(quat_t q);
float quat_dot(quat_t p, quat_t q);
float quat_norm(quat_t q);
/* Unit quaternion in the direction of q; identity for a zero quaternion. */
quat_t quat_normalise(quat_t q);
/* R(q) v, for a unit q. */
vec3_t quat_rotate(quat_t q, vec3_t v);
/* R(q)^T v, for a unit q. */
vec3_t quat_rotate_inverse(quat_t q, vec3_t v);
/* Unit quaternion of the rotation vector r (axis times angle). */
quat_t quat_from_rotation_vector(vec3_t r);
/* Row-major R(q), for a unit q. */
void quat_to_matrix(quat_t q, float m[3][3]);
/* Rotation angle from p to q in [0, pi], double cover folded. */
float quat_angle_between(quat_t p, quat_t q);

#endif
