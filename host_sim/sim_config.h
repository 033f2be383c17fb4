/* A configuration the estimator refuses, said in the command line's words: the option the
 * user gave (with its value as parsed), the estimator_config_t member and the rule it
 * breaks, from estimator_validate (estimator.h: this build's rules, the fixed-point
 * build's format limits included):
 *   --upper-arm 16: upper_arm_m must be within [0.1, 0.6] m
 *   --accel-b (not given, 0.22): accel_b_m must lie between the shoulder and the elbow
 *   gravity_mps2 must be within [9.7, 9.9] m/s^2 (the Earth's)     (a member no option sets)
 * "not given" names the option that would set the member when the user did not give it:
 * the value is then the default, or in the board modes the board's setting; "from FILE"
 * says a calibration file set it. */
#ifndef ARMPOSE_SIM_CONFIG_H
#define ARMPOSE_SIM_CONFIG_H

#include <stdbool.h>
#include <stddef.h>

#include "armpose/estimator.h"

/* Which of the options that set estimator_config_t members were given. */
typedef struct {
    bool upper_arm;
    bool forearm;
    bool accel_a;
    bool accel_b;
    bool accel_a_pos;
    bool accel_b_pos;
    bool shoulder;
    bool mount;
    bool handle_offset;
    bool sensor_filter;
    bool no_gate;
    /* --calibration FILE.json: where the geometry no option gave came from (or NULL). */
    const char *calibration_file;
} sim_options_given_t;

/* Longest message: an option, four values, a member's name and its rule. */
#define SIM_CONFIG_FAULT_MAX 320u

/* NULL when estimator_validate accepts config; otherwise the message in out (at least
 * SIM_CONFIG_FAULT_MAX bytes), which is returned. */
const char *sim_config_fault(const estimator_config_t *config, const sim_options_given_t *given,
                             char *out);

#endif
