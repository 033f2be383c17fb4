#include "reference_filter.h"

#include <math.h>
#include <stddef.h>

#define N REFERENCE_N

void reference_predict_rate(double x[N], double p[N][N], double a, double rate_var, double bias_var)
{
    for (int i = 0; i < 3; i++) {
        if (x != NULL) {
            x[i] *= a;
        }
        for (int j = 0; j < N; j++) {
            p[i][j] *= a;
            p[j][i] *= a;
        }
        p[i][i] += rate_var;
        p[3 + i][3 + i] += bias_var;
    }
}

void reference_attitude_transition(quat_d q, quat_d dq, double dt, double f[N][N])
{
    double h = 0.5 * dt;
    const double b[4][3] = {{-h * q.x, -h * q.y, -h * q.z},
                            {h * q.w, -h * q.z, h * q.y},
                            {h * q.z, h * q.w, -h * q.x},
                            {-h * q.y, h * q.x, h * q.w}};
    const double m[4][4] = {{dq.w, -dq.x, -dq.y, -dq.z},
                            {dq.x, dq.w, dq.z, -dq.y},
                            {dq.y, -dq.z, dq.w, dq.x},
                            {dq.z, dq.y, -dq.x, dq.w}};
    for (int i = 0; i < N; i++) {
        for (int j = 0; j < N; j++) {
            f[i][j] = i == j ? 1.0 : 0.0;
        }
    }
    for (int r = 0; r < 4; r++) {
        for (int k = 0; k < 3; k++) {
            f[6 + r][k] = b[r][k];
        }
        for (int k = 0; k < 4; k++) {
            f[6 + r][6 + k] = m[r][k];
        }
    }
}

void reference_sandwich(double f[N][N], double p[N][N], const double qd[N], double out[N][N])
{
    double fp[N][N];
    for (int i = 0; i < N; i++) {
        for (int j = 0; j < N; j++) {
            double s = 0.0;
            for (int k = 0; k < N; k++) {
                s += f[i][k] * p[k][j];
            }
            fp[i][j] = s;
        }
    }
    for (int i = 0; i < N; i++) {
        for (int j = 0; j < N; j++) {
            double s = 0.0;
            for (int k = 0; k < N; k++) {
                s += fp[i][k] * f[j][k];
            }
            out[i][j] = s + (i == j ? qd[i] : 0.0);
        }
    }
    for (int i = 0; i < N; i++) {
        for (int j = 0; j < i; j++) {
            out[i][j] = out[j][i] = 0.5 * (out[i][j] + out[j][i]);
        }
    }
}

void reference_update_row(double x[N], double p[N][N], const double h[N], double variance,
                          double innovation)
{
    double u[N], s = variance;
    for (int i = 0; i < N; i++) {
        u[i] = 0.0;
        for (int k = 0; k < N; k++) {
            u[i] += p[i][k] * h[k];
        }
    }
    for (int k = 0; k < N; k++) {
        s += h[k] * u[k];
    }
    for (int i = 0; i < N; i++) {
        if (x != NULL) {
            x[i] += u[i] * innovation / s;
        }
        for (int j = 0; j < N; j++) {
            p[i][j] -= u[i] * u[j] / s;
        }
    }
}
