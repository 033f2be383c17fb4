/* Configuration over CAN: ConfigRequest (0x080, tool to board) in, ConfigResponse (0x081)
 * out (firmware/can/armpose.dbc). This layer decodes and screens a request; the
 * application acts on it, checks each parameter's own bounds and answers.
 *
 * A frame that fails the guard (length, CRC, repeated counter) is dropped unanswered, as a
 * corrupted or duplicated request must not act. A well-formed frame whose content makes no
 * sense is answered: the tool has to learn why nothing happened. */
#ifndef ARMPOSE_CONFIG_LINK_H
#define ARMPOSE_CONFIG_LINK_H

#include <stdint.h>

#include "can_frame_guard.h"
#include "armpose/check_result.h"
#include "hal_can.h"

#define CONFIG_LINK_REQUEST_ID 0x080u
#define CONFIG_LINK_RESPONSE_ID 0x081u
/* Requests come on demand, so any new counter is fine; only a repeat is a duplicate. */
#define CONFIG_LINK_MAX_COUNTER_STEP 15u

/* Values of the DBC's VAL_ tables (tests/test_config_link.c holds them equal). */
typedef enum {
    CAN_CONFIG_OP_READ = 0,
    CAN_CONFIG_OP_WRITE = 1,
    CAN_CONFIG_OP_SAVE_TO_FLASH = 2,
    CAN_CONFIG_OP_RESET_FILTER = 3,
    CAN_CONFIG_OP_RESTORE_DEFAULTS = 4,
    /* The board's calibration (app_calibration.h); ParameterId is ignored. */
    CAN_CONFIG_OP_START_CALIBRATION = 5,  /* Value: seconds to collect, 0 the default */
    CAN_CONFIG_OP_FINISH_CALIBRATION = 6, /* solve what was collected, now */
    CAN_CONFIG_OP_ACCEPT_CALIBRATION = 7, /* into the settings, saved to flash */
    CAN_CONFIG_OP_REJECT_CALIBRATION = 8  /* drop collection or result */
} can_config_operation_t;

typedef enum {
    CAN_CONFIG_PARAM_NONE = 0,
    CAN_CONFIG_PARAM_UPPER_ARM_LENGTH = 1, /* m */
    CAN_CONFIG_PARAM_FOREARM_LENGTH = 2,   /* m */
    CAN_CONFIG_PARAM_ACCEL_A_DISTANCE = 3, /* m, from the shoulder centre */
    CAN_CONFIG_PARAM_ACCEL_B_DISTANCE = 4, /* m */
    CAN_CONFIG_PARAM_POSTURE_RATE = 5,     /* Hz, at most CAN_MAX_POSTURE_RATE_HZ */
    CAN_CONFIG_PARAM_STATUS_RATE = 6,      /* Hz */
    CAN_CONFIG_PARAM_POSE_TIMEOUT = 7,     /* ms without a pose before it is stale */
    CAN_CONFIG_PARAM_POSE_FAULT = 8,       /* ms without a pose before a fault */
    /* The calibration's geometry (app_settings.h says how each is read and written). */
    CAN_CONFIG_PARAM_SHOULDER_X = 9, /* m, robot base frame */
    CAN_CONFIG_PARAM_SHOULDER_Y = 10,
    CAN_CONFIG_PARAM_SHOULDER_Z = 11,
    CAN_CONFIG_PARAM_MOUNT_Q1 = 12, /* the mount's vector part, q0 >= 0 implied */
    CAN_CONFIG_PARAM_MOUNT_Q2 = 13,
    CAN_CONFIG_PARAM_MOUNT_Q3 = 14,
    CAN_CONFIG_PARAM_ACCEL_A_X = 15, /* m, upper-arm frame */
    CAN_CONFIG_PARAM_ACCEL_A_Y = 16,
    CAN_CONFIG_PARAM_ACCEL_A_Z = 17,
    CAN_CONFIG_PARAM_ACCEL_B_X = 18,
    CAN_CONFIG_PARAM_ACCEL_B_Y = 19,
    CAN_CONFIG_PARAM_ACCEL_B_Z = 20,
    CAN_CONFIG_PARAM_COUNT
} can_config_parameter_t;

typedef enum {
    CAN_CONFIG_RESULT_OK = 0,
    CAN_CONFIG_RESULT_UNKNOWN_PARAMETER = 1,
    CAN_CONFIG_RESULT_OUT_OF_RANGE = 2,
    CAN_CONFIG_RESULT_BUSY = 3,
    CAN_CONFIG_RESULT_STORAGE_ERROR = 4,
    CAN_CONFIG_RESULT_BAD_REQUEST = 5
} can_config_result_t;

typedef struct {
    uint8_t operation;    /* as received, 0..15 */
    uint8_t parameter_id; /* as received, 0..255 */
    float value;          /* as received: any bit pattern, NaN included */
    uint8_t counter;
    /* CAN_CONFIG_RESULT_OK, or what to answer without acting: BAD_REQUEST (unknown
     * operation), UNKNOWN_PARAMETER (Read or Write of an id outside 1..20), OUT_OF_RANGE
     * (Write of a value outside the DBC's -60000..60000 or not finite, or a negative one to
     * parameters 1..8, which took none before the range grew for the positions). */
    uint8_t result;
} can_config_request_t;

typedef struct {
    uint8_t operation;
    uint8_t parameter_id;
    uint8_t result; /* can_config_result_t */
    float value;
    uint8_t counter; /* the request's, so that the tool can match them */
} can_config_response_t;

typedef struct {
    can_counter_channel_t channel;
} config_link_t;

void config_link_init(config_link_t *link);
/* CAN_REJECT_NONE and *request filled, or why the frame was dropped (*request untouched). */
ARMPOSE_CHECK_RESULT
can_reject_t config_link_receive(config_link_t *link, const hal_can_frame_t *frame,
                                 can_config_request_t *request);
/* The answer to a request: operation, parameter and counter echoed. */
can_config_response_t config_link_answer(const can_config_request_t *request, uint8_t result,
                                         float value);
/* A sealed ConfigResponse frame; operation and result are sent in their 4 bits. */
void config_link_encode_response(const can_config_response_t *response, hal_can_frame_t *frame);

#endif
