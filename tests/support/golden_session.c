#include "golden_session.h"

#include <math.h>

#include "test_support.h"

FILE *golden_open(const char *name)
{
    char path[512];
    snprintf(path, sizeof path, "%s/%s", GOLDEN_DIR, name);
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        fail_msg("cannot open %s", path);
    }
    char header[4096];
    assert_non_null(fgets(header, sizeof header, f));
    return f;
}

bool golden_read_row(FILE *f, golden_row_t *row)
{
    double v[32];
    for (int i = 0; i < 32; i++) {
        if (fscanf(f, i == 0 ? "%lf" : ",%lf", &v[i]) != 1) {
            return false;
        }
    }
    row->t = v[0];
    row->sample.dt_s = 0.0f;
    row->sample.gyro_radps = (vec3_t){(float)v[1], (float)v[2], (float)v[3]};
    row->sample.accel_a_mps2 = (vec3_t){(float)v[4], (float)v[5], (float)v[6]};
    row->sample.accel_b_mps2 = (vec3_t){(float)v[7], (float)v[8], (float)v[9]};
    row->sample.wrist_m = (vec3_t){(float)v[10], (float)v[11], (float)v[12]};
    row->sample.hand = (quat_t){(float)v[13], (float)v[14], (float)v[15], (float)v[16]};
    row->sample.sensor_flags = 0;
    row->qs = (quat_t){(float)v[17], (float)v[18], (float)v[19], (float)v[20]};
    for (int i = 0; i < 7; i++) {
        row->theta[i] = (float)v[21 + i];
    }
    row->bias = (vec3_t){(float)v[28], (float)v[29], (float)v[30]};
    row->flags = (uint32_t)v[31];
    return true;
}

golden_score_t golden_replay(const char *name, golden_step_t step, void *context)
{
    FILE *f = golden_open(name);
    golden_score_t score = {0};
    double sum_sq[7] = {0};
    double previous_t = 0.0;
    golden_row_t row;
    while (golden_read_row(f, &row)) {
        row.sample.dt_s = score.rows == 0 ? 0.0f : (float)(row.t - previous_t);
        previous_t = row.t;
        estimator_output_t out;
        score.flag_mismatches += step(context, &row.sample, &out) != row.flags;
        for (int i = 0; i < 7; i++) {
            double d = (double)out.theta_rad[i] - (double)row.theta[i];
            sum_sq[i] += d * d;
        }
        score.worst_qs_rad = fmax(score.worst_qs_rad, (double)quat_angle_between(out.qs, row.qs));
        score.rows++;
    }
    fclose(f);
    assert_true(score.rows > 1000);
    for (int i = 0; i < 7; i++) {
        score.worst_joint_rms_rad = fmax(score.worst_joint_rms_rad, sqrt(sum_sq[i] / score.rows));
    }
    return score;
}
