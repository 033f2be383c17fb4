/* A session row in the estimator's types, for every replay (host_sim, the emulated images):
 * one rule for values a float cannot hold and one column-to-field mapping, so that each build
 * hands the estimator the same sample from the same row. */
#ifndef ARMPOSE_SESSION_SAMPLE_H
#define ARMPOSE_SESSION_SAMPLE_H

#include "armpose/estimator.h"
#include "session_stream.h"

/* value as a float; beyond the float range inf (a double to float conversion out of range is
 * undefined behaviour in C, and such a value is as unusable as inf: the estimator rejects
 * the sample). */
float session_float(double value);

/* The row's robot pose, as the application receives it. */
vec3_t session_wrist(const session_values_t *row);
quat_t session_hand(const session_values_t *row);

/* The row's SI columns as a sample: dt_s and sensor_flags 0 (the caller knows the previous
 * row), the columns a mode does not read 0 as well. */
void session_sample_from_row(const session_values_t *row, estimator_sample_t *sample);

#endif
