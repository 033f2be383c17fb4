#include "armpose/euler_zxz.h"
#include "armpose/arctangent.h"

#include <math.h>
#include <stddef.h>
#include <stdint.h>

#define PI_F 3.14159265358979323846f
#define TWO_PI_F 6.28318530717958647692f

quat_t zxz_to_quat(const float angles[3])
{
    float half_sum = 0.5f * (angles[0] + angles[2]);
    float half_difference = 0.5f * (angles[0] - angles[2]);
    float c = cosf(0.5f * angles[1]);
    float s = sinf(0.5f * angles[1]);
    return (quat_t){c * cosf(half_sum), s * cosf(half_difference), s * sinf(half_difference),
                    c * sinf(half_sum)};
}

static float nearest_turn(float angle, float reference)
{
    float turns = (reference - angle) * (1.0f / TWO_PI_F);
    /* Continuous motion keeps most angles within half a turn of the reference: no rounding
     * call then. Beyond 2^23 turns a float angle has no fraction left to keep. */
    if (fabsf(turns) < 0.5f || !(fabsf(turns) < 8388608.0f)) {
        return angle;
    }
    return angle + TWO_PI_F * (float)(int32_t)(turns + (turns > 0.0f ? 0.5f : -0.5f));
}

static float squared_distance(const float a[3], const float b[3])
{
    float d0 = a[0] - b[0], d1 = a[1] - b[1], d2 = a[2] - b[2];
    return d0 * d0 + d1 * d1 + d2 * d2;
}

bool zxz_from_quat(quat_t q, const float previous[3], float angles[3])
{
    float s = sqrtf(q.x * q.x + q.y * q.y);
    float c = sqrtf(q.w * q.w + q.z * q.z);
    float l1 = previous != NULL ? previous[0] : 0.0f;
    float l2 = 2.0f * arctangent2(s, c);
    float l3;
    bool gimbal = true;
    if (s < ZXZ_GIMBAL_EPSILON) {
        l3 = 2.0f * arctangent2(q.z, q.w) - l1;
    } else if (c < ZXZ_GIMBAL_EPSILON) {
        l3 = l1 - 2.0f * arctangent2(q.y, q.x);
    } else {
        float sum = 2.0f * arctangent2(q.z, q.w);
        float difference = 2.0f * arctangent2(q.y, q.x);
        l1 = 0.5f * (sum + difference);
        l3 = 0.5f * (sum - difference);
        gimbal = false;
    }
    float reference[3] = {0.0f, 0.0f, 0.0f};
    if (previous != NULL) {
        reference[0] = previous[0];
        reference[1] = previous[1];
        reference[2] = previous[2];
    }
    /* l2 is shifted by turns too (only with history, so the default stays in [0, pi]):
     * through l2 = pi the continuous solution is pi + delta = -(pi - delta) + 2 pi. */
    float best[3] = {nearest_turn(l1, reference[0]),
                     previous != NULL ? nearest_turn(l2, reference[1]) : l2,
                     nearest_turn(l3, reference[2])};
    if (previous != NULL && !gimbal) {
        float flipped[3] = {nearest_turn(l1 + PI_F, reference[0]), nearest_turn(-l2, reference[1]),
                            nearest_turn(l3 + PI_F, reference[2])};
        if (squared_distance(flipped, reference) < squared_distance(best, reference)) {
            best[0] = flipped[0];
            best[1] = flipped[1];
            best[2] = flipped[2];
        }
    }
    angles[0] = best[0];
    angles[1] = best[1];
    angles[2] = best[2];
    return gimbal;
}
