/* Session rows as estimator samples (session_sample.h). */
#include "session_sample.h"

#include <float.h>
#include <math.h>
#include <string.h>

float session_float(double value)
{
    if (value > (double)FLT_MAX) {
        return INFINITY;
    }
    if (value < -(double)FLT_MAX) {
        return -INFINITY;
    }
    return (float)value;
}

static vec3_t session_vec3(const double *v)
{
    return (vec3_t){session_float(v[0]), session_float(v[1]), session_float(v[2])};
}

vec3_t session_wrist(const session_values_t *row)
{
    return session_vec3(&row->value[SESSION_COL_WRIST_X]);
}

quat_t session_hand(const session_values_t *row)
{
    const double *v = row->value;
    return (quat_t){session_float(v[SESSION_COL_HAND_Q0]), session_float(v[SESSION_COL_HAND_Q1]),
                    session_float(v[SESSION_COL_HAND_Q2]), session_float(v[SESSION_COL_HAND_Q3])};
}

void session_sample_from_row(const session_values_t *row, estimator_sample_t *sample)
{
    memset(sample, 0, sizeof *sample);
    sample->gyro_radps = session_vec3(&row->value[SESSION_COL_GYRO_X]);
    sample->accel_a_mps2 = session_vec3(&row->value[SESSION_COL_ACC_A_X]);
    sample->accel_b_mps2 = session_vec3(&row->value[SESSION_COL_ACC_B_X]);
    sample->wrist_m = session_wrist(row);
    sample->hand = session_hand(row);
}
