/* armpose-sim's command line: what the options ask for, parsed and checked against each
 * other, and the help text that documents them (with the formats and exit statuses). A
 * --calibration file is read here too: its parameters fill the members no option gave. */
#ifndef ARMPOSE_SIM_OPTIONS_H
#define ARMPOSE_SIM_OPTIONS_H

#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>

#include "calibration_file.h"
#include "armpose/estimator.h"
#include "host_hal.h"
#include "sim_config.h"
#include "sim_text.h"

typedef struct {
    const char *input;
    const char *output;
    bool quiet;
    bool help;
    bool adc;
    estimator_config_t config;
    /* The board modes (--adc-replay). */
    const char *adc_replay;
    const char *can_in;
    const char *can_out;
    const char *can_iface;
    const char *storage;
    uint32_t pace_timeout_ms;
    uint32_t start_timeout_ms;
    /* Calibration: --calibrate fits the session's parameters into calibration_out;
     * calibration_in sets the members no option gave. */
    bool calibrate;
    const char *calibration_out;
    const char *calibration_in;
    host_geometry_t geometry;  /* which geometry options were given */
    sim_options_given_t given; /* which configuration options were given */
} sim_options_t;

/* The longest message: a path and what reading it said. */
#define SIM_OPTIONS_ERROR_MAX (SIM_TEXT_PATH + CALIBRATION_FILE_ERROR_MAX + 256u)

typedef struct {
    /* true: the command line breaks a rule (exit status 2, and a pointer to --help);
     * false: the --calibration file cannot be read (exit status 1). */
    bool usage;
    char message[SIM_OPTIONS_ERROR_MAX]; /* without the program's name */
} sim_options_error_t;

/* argv[1, argc) into *options (argv's strings stay referenced). With --help, true without
 * the checks of the options against each other. False with *error set. */
bool sim_options_parse(int argc, char **argv, sim_options_t *options, sim_options_error_t *error);
/* The --help text. */
void sim_options_print_help(FILE *out);

#endif
