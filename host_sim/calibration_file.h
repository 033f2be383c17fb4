/* The calibration file (docs/host-simulator.md, file formats): one JSON object with the
 * keys upper_arm_m, forearm_m, shoulder_m [3], mount [4, scalar first, board to upper arm],
 * accel_a_m [3], accel_b_m [3], gyro_bias_radps [3], uncertainty (the same keys, one
 * standard deviation), quality {"verdict": "good" | "poor", "reasons": [text...]} and
 * samples_used. */
#ifndef ARMPOSE_CALIBRATION_FILE_H
#define ARMPOSE_CALIBRATION_FILE_H

#include <stdbool.h>
#include <stdio.h>

#include "armpose/calibration.h"
#include "armpose/check_result.h"

#define CALIBRATION_FILE_ERROR_MAX 256u

/* Writes the result; false on a write error (errno set). */
bool calibration_file_write(FILE *out, const calibration_result_t *result);

/* Reads the parameters (the uncertainty and quality are for people and are not read back).
 * False with a message in error (CALIBRATION_FILE_ERROR_MAX bytes): a file that is not one
 * JSON object, a missing or repeated key, a value of the wrong kind or length, a number
 * that is not finite as a float. The values' plausibility is the estimator's to judge. */
ARMPOSE_CHECK_RESULT
bool calibration_file_read(FILE *in, calibration_parameters_t *parameters, char *error);

#endif
