/* A refused configuration in the command line's words: see sim_config.h. */
#include "sim_config.h"

#include "sim_text.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef enum {
    SETTER_NONE = 0,
    SETTER_UPPER_ARM,
    SETTER_FOREARM,
    SETTER_ACCEL_A,
    SETTER_ACCEL_B,
    SETTER_ACCEL_A_POS,
    SETTER_ACCEL_B_POS,
    SETTER_SHOULDER,
    SETTER_MOUNT,
    SETTER_HANDLE_OFFSET,
    SETTER_SENSOR_FILTER,
    SETTER_NO_GATE
} setter_t;

/* The option that sets a member, by the member's name as estimator_validate gives it
 * ("handle_offset" or one of its components, "handle_offset.w"). */
static setter_t setter_of(const char *field)
{
    static const struct {
        const char *member;
        setter_t setter;
    } table[] = {
        {"upper_arm_m", SETTER_UPPER_ARM},
        {"forearm_m", SETTER_FOREARM},
        {"accel_a_m", SETTER_ACCEL_A},
        {"accel_b_m", SETTER_ACCEL_B},
        {"shoulder_m", SETTER_SHOULDER},
        {"mount", SETTER_MOUNT},
        {"handle_offset", SETTER_HANDLE_OFFSET},
        {"accel_filter_hz", SETTER_SENSOR_FILTER},
        {"gyro_filter_hz", SETTER_SENSOR_FILTER},
        {"gate_enabled", SETTER_NO_GATE},
    };
    size_t i;
    if (field == NULL) {
        return SETTER_NONE;
    }
    for (i = 0; i < sizeof table / sizeof table[0]; i++) {
        size_t n = strlen(table[i].member);
        if (strncmp(field, table[i].member, n) == 0 && (field[n] == '\0' || field[n] == '.')) {
            return table[i].setter;
        }
    }
    return SETTER_NONE;
}

/* The shortest text that reads back as the same float: 0.6000001 stays 0.6000001 and is
 * not shown as 0.6, next to a rule that says 0.6 is allowed. */
static void format_float(char *out, size_t size, float value)
{
    int precision = 1;
    while (precision < 9) {
        (void)snprintf(out, size, "%.*g", precision, (double)value);
        if ((float)strtod(out, NULL) == value) {
            break;
        }
        precision++;
    }
    /* 40 reads back from "4e+01" already; as it was typed is clearer, while it is short. */
    while (precision < 9 && strchr(out, 'e') != NULL && fabsf(value) >= 1.0f &&
           fabsf(value) < 1e9f) {
        precision++;
        (void)snprintf(out, size, "%.*g", precision, (double)value);
    }
    if (precision == 9) {
        (void)snprintf(out, size, "%.9g", (double)value);
    }
}

/* The values of a setter's members, comma-separated, as the option takes them. */
static void format_values(char *out, size_t size, setter_t setter, const estimator_config_t *c)
{
    float values[4];
    size_t count = 1;
    size_t used = 0;
    size_t i;
    switch (setter) {
        case SETTER_UPPER_ARM:
            values[0] = c->upper_arm_m;
            break;
        case SETTER_FOREARM:
            values[0] = c->forearm_m;
            break;
        case SETTER_ACCEL_A:
            values[0] = -c->accel_a_m.z;
            break;
        case SETTER_ACCEL_B:
            values[0] = -c->accel_b_m.z;
            break;
        case SETTER_ACCEL_A_POS:
        case SETTER_ACCEL_B_POS:
        case SETTER_SHOULDER: {
            const vec3_t *v = setter == SETTER_ACCEL_A_POS   ? &c->accel_a_m
                              : setter == SETTER_ACCEL_B_POS ? &c->accel_b_m
                                                             : &c->shoulder_m;
            values[0] = v->x;
            values[1] = v->y;
            values[2] = v->z;
            count = 3;
            break;
        }
        case SETTER_MOUNT:
        case SETTER_HANDLE_OFFSET: {
            const quat_t *q = setter == SETTER_MOUNT ? &c->mount : &c->handle_offset;
            values[0] = q->w;
            values[1] = q->x;
            values[2] = q->y;
            values[3] = q->z;
            count = 4;
            break;
        }
        case SETTER_SENSOR_FILTER:
            values[0] = c->accel_filter_hz;
            values[1] = c->gyro_filter_hz;
            count = 2;
            break;
        case SETTER_NO_GATE:
        case SETTER_NONE:
            out[0] = '\0'; /* a flag: no value */
            return;
    }
    out[0] = '\0';
    for (i = 0; i < count && used + 1 < size; i++) {
        char number[32];
        int n;
        format_float(number, sizeof number, values[i]);
        n = snprintf(out + used, size - used, "%s%s", i > 0 ? "," : "", number);
        if (n < 0) {
            break;
        }
        used += (size_t)n;
    }
}

const char *sim_config_fault(const estimator_config_t *config, const sim_options_given_t *given,
                             char *out)
{
    static const char *const option_names[] = {
        [SETTER_NONE] = "",
        [SETTER_UPPER_ARM] = "--upper-arm",
        [SETTER_FOREARM] = "--forearm",
        [SETTER_ACCEL_A] = "--accel-a",
        [SETTER_ACCEL_B] = "--accel-b",
        [SETTER_ACCEL_A_POS] = "--accel-a-pos",
        [SETTER_ACCEL_B_POS] = "--accel-b-pos",
        [SETTER_SHOULDER] = "--shoulder",
        [SETTER_MOUNT] = "--mount",
        [SETTER_HANDLE_OFFSET] = "--handle-offset",
        [SETTER_SENSOR_FILTER] = "--sensor-filter-hz",
        [SETTER_NO_GATE] = "--no-gate",
    };
    estimator_config_fault_t fault;
    char values[160];
    setter_t setter;
    bool was_given = false;
    const char *rule;

    if (estimator_validate(config, &fault) == ESTIMATOR_OK) {
        return NULL;
    }
    rule = fault.rule != NULL ? fault.rule : estimator_error_string(fault.error);
    setter = setter_of(fault.field);
    /* A point's position was given whole, or as a distance down the axis. */
    if (setter == SETTER_ACCEL_A && given->accel_a_pos) {
        setter = SETTER_ACCEL_A_POS;
    } else if (setter == SETTER_ACCEL_B && given->accel_b_pos) {
        setter = SETTER_ACCEL_B_POS;
    }
    if (setter == SETTER_NONE || config == NULL) {
        (void)snprintf(out, SIM_CONFIG_FAULT_MAX, "%s%s%s", fault.field != NULL ? fault.field : "",
                       fault.field != NULL ? " " : "", rule);
        return out;
    }
    switch (setter) {
        case SETTER_UPPER_ARM:
            was_given = given->upper_arm;
            break;
        case SETTER_FOREARM:
            was_given = given->forearm;
            break;
        case SETTER_ACCEL_A:
            was_given = given->accel_a;
            break;
        case SETTER_ACCEL_B:
            was_given = given->accel_b;
            break;
        case SETTER_ACCEL_A_POS:
            was_given = given->accel_a_pos;
            break;
        case SETTER_ACCEL_B_POS:
            was_given = given->accel_b_pos;
            break;
        case SETTER_SHOULDER:
            was_given = given->shoulder;
            break;
        case SETTER_MOUNT:
            was_given = given->mount;
            break;
        case SETTER_HANDLE_OFFSET:
            was_given = given->handle_offset;
            break;
        case SETTER_SENSOR_FILTER:
            was_given = given->sensor_filter;
            break;
        case SETTER_NO_GATE:
            was_given = given->no_gate;
            break;
        case SETTER_NONE:
            break;
    }
    if (!was_given && given->calibration_file != NULL &&
        (setter == SETTER_UPPER_ARM || setter == SETTER_FOREARM || setter == SETTER_ACCEL_A ||
         setter == SETTER_ACCEL_B || setter == SETTER_SHOULDER || setter == SETTER_MOUNT)) {
        char file[SIM_TEXT_SHORT];
        /* The file holds positions: show them as --accel-a-pos would take them. */
        setter_t shown = setter == SETTER_ACCEL_A   ? SETTER_ACCEL_A_POS
                         : setter == SETTER_ACCEL_B ? SETTER_ACCEL_B_POS
                                                    : setter;
        format_values(values, sizeof values, shown, config);
        (void)snprintf(out, SIM_CONFIG_FAULT_MAX, "%s (from %s, %s): %s %s", option_names[shown],
                       sim_text_escape_string(file, sizeof file, given->calibration_file), values,
                       fault.field, rule);
        return out;
    }
    format_values(values, sizeof values, setter, config);
    if (was_given) {
        (void)snprintf(out, SIM_CONFIG_FAULT_MAX, "%s%s%s: %s %s", option_names[setter],
                       values[0] != '\0' ? " " : "", values, fault.field, rule);
    } else {
        (void)snprintf(out, SIM_CONFIG_FAULT_MAX, "%s (not given%s%s): %s %s", option_names[setter],
                       values[0] != '\0' ? ", " : "", values, fault.field, rule);
    }
    return out;
}
