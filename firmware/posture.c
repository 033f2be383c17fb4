#include "armpose/posture.h"
#include "armpose/arctangent.h"

#include <math.h>
#include <stddef.h>

#include "armpose/arm_kinematics.h"
#include "armpose/euler_zxz.h"

/* |sin(l2)| of T^-1(q) for a unit q, as 2 |sin(l2/2)| |cos(l2/2)|: no sinf of the angle. */
static float middle_sine(quat_t q)
{
    return 2.0f * sqrtf((q.x * q.x + q.y * q.y) * (q.w * q.w + q.z * q.z));
}

void posture_compute(posture_t *posture, quat_t qs, float elbow_sine, quat_t hand,
                     const posture_t *previous, float gimbal_sine)
{
    float theta4 = arcsine(elbow_sine);
    quat_t qe = arm_elbow_quat_from_sine(elbow_sine);
    quat_t qw = quat_multiply(quat_conjugate(quat_multiply(qs, qe)), hand);
    /* The robot's hand quaternion may come with either sign; keep Q_w's continuous. */
    if (previous != NULL && quat_dot(qw, previous->qw) < 0.0f) {
        qw = (quat_t){-qw.w, -qw.x, -qw.y, -qw.z};
    }
    bool lock_shoulder = zxz_from_quat(qs, previous != NULL ? &previous->theta_rad[0] : NULL,
                                       &posture->theta_rad[0]);
    bool lock_wrist = zxz_from_quat(qw, previous != NULL ? &previous->theta_rad[4] : NULL,
                                    &posture->theta_rad[4]);
    posture->theta_rad[3] = theta4;
    posture->qs = qs;
    posture->qe = qe;
    posture->qw = qw;
    posture->gimbal_shoulder = lock_shoulder || middle_sine(qs) < gimbal_sine;
    posture->gimbal_wrist = lock_wrist || middle_sine(qw) < gimbal_sine;
}
