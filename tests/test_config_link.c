/* Configuration requests and responses over CAN: the guard, the screening of a request's
 * content, and the response frame. */
#include "test_support.h"

#include <math.h>
#include <string.h>

#include "generated/armpose_can.h"
#include "can_crc8.h"
#include "config_link.h"

static hal_can_frame_t request_frame(uint8_t operation, uint8_t parameter, float value,
                                     uint8_t counter)
{
    struct armpose_can_config_request_t m;
    armpose_can_config_request_init(&m);
    m.operation = operation;
    m.parameter_id = parameter;
    m.value = value;
    m.counter = counter;
    hal_can_frame_t frame;
    memset(&frame, 0, sizeof frame);
    frame.id = ARMPOSE_CAN_CONFIG_REQUEST_FRAME_ID;
    frame.dlc = 8;
    assert_int_equal(armpose_can_config_request_pack(frame.data, &m, 8), 8);
    can_frame_seal(&frame);
    return frame;
}

/* Receives one request on a fresh link: the screening result, or 100 + the reject. */
static unsigned screened(uint8_t operation, uint8_t parameter, float value)
{
    config_link_t link;
    config_link_init(&link);
    hal_can_frame_t frame = request_frame(operation, parameter, value, 0);
    can_config_request_t request;
    can_reject_t reject = config_link_receive(&link, &frame, &request);
    return reject == CAN_REJECT_NONE ? request.result : 100u + (unsigned)reject;
}

static void test_enums_are_the_dbc_tables(void **state)
{
    (void)state;
    assert_int_equal(CONFIG_LINK_REQUEST_ID, ARMPOSE_CAN_CONFIG_REQUEST_FRAME_ID);
    assert_int_equal(CONFIG_LINK_RESPONSE_ID, ARMPOSE_CAN_CONFIG_RESPONSE_FRAME_ID);
    assert_int_equal(CAN_CONFIG_OP_READ, ARMPOSE_CAN_CONFIG_REQUEST_OPERATION_READ_CHOICE);
    assert_int_equal(CAN_CONFIG_OP_WRITE, ARMPOSE_CAN_CONFIG_REQUEST_OPERATION_WRITE_CHOICE);
    assert_int_equal(CAN_CONFIG_OP_SAVE_TO_FLASH,
                     ARMPOSE_CAN_CONFIG_REQUEST_OPERATION_SAVE_TO_FLASH_CHOICE);
    assert_int_equal(CAN_CONFIG_OP_RESET_FILTER,
                     ARMPOSE_CAN_CONFIG_REQUEST_OPERATION_RESET_FILTER_CHOICE);
    assert_int_equal(CAN_CONFIG_OP_RESTORE_DEFAULTS,
                     ARMPOSE_CAN_CONFIG_REQUEST_OPERATION_RESTORE_DEFAULTS_CHOICE);
    assert_int_equal(CAN_CONFIG_PARAM_NONE, ARMPOSE_CAN_CONFIG_REQUEST_PARAMETER_ID_NONE_CHOICE);
    assert_int_equal(CAN_CONFIG_PARAM_UPPER_ARM_LENGTH,
                     ARMPOSE_CAN_CONFIG_REQUEST_PARAMETER_ID_UPPER_ARM_LENGTH_CHOICE);
    assert_int_equal(CAN_CONFIG_PARAM_FOREARM_LENGTH,
                     ARMPOSE_CAN_CONFIG_REQUEST_PARAMETER_ID_FOREARM_LENGTH_CHOICE);
    assert_int_equal(CAN_CONFIG_PARAM_ACCEL_A_DISTANCE,
                     ARMPOSE_CAN_CONFIG_REQUEST_PARAMETER_ID_ACCEL_A_DISTANCE_CHOICE);
    assert_int_equal(CAN_CONFIG_PARAM_ACCEL_B_DISTANCE,
                     ARMPOSE_CAN_CONFIG_REQUEST_PARAMETER_ID_ACCEL_B_DISTANCE_CHOICE);
    assert_int_equal(CAN_CONFIG_PARAM_POSTURE_RATE,
                     ARMPOSE_CAN_CONFIG_REQUEST_PARAMETER_ID_POSTURE_RATE_CHOICE);
    assert_int_equal(CAN_CONFIG_PARAM_STATUS_RATE,
                     ARMPOSE_CAN_CONFIG_REQUEST_PARAMETER_ID_STATUS_RATE_CHOICE);
    assert_int_equal(CAN_CONFIG_PARAM_POSE_TIMEOUT,
                     ARMPOSE_CAN_CONFIG_REQUEST_PARAMETER_ID_POSE_TIMEOUT_CHOICE);
    assert_int_equal(CAN_CONFIG_PARAM_POSE_FAULT,
                     ARMPOSE_CAN_CONFIG_REQUEST_PARAMETER_ID_POSE_FAULT_CHOICE);
    assert_int_equal(CAN_CONFIG_PARAM_SHOULDER_X,
                     ARMPOSE_CAN_CONFIG_REQUEST_PARAMETER_ID_SHOULDER_X_CHOICE);
    assert_int_equal(CAN_CONFIG_PARAM_SHOULDER_Z,
                     ARMPOSE_CAN_CONFIG_REQUEST_PARAMETER_ID_SHOULDER_Z_CHOICE);
    assert_int_equal(CAN_CONFIG_PARAM_MOUNT_Q1,
                     ARMPOSE_CAN_CONFIG_REQUEST_PARAMETER_ID_MOUNT_Q1_CHOICE);
    assert_int_equal(CAN_CONFIG_PARAM_MOUNT_Q3,
                     ARMPOSE_CAN_CONFIG_REQUEST_PARAMETER_ID_MOUNT_Q3_CHOICE);
    assert_int_equal(CAN_CONFIG_PARAM_ACCEL_A_X,
                     ARMPOSE_CAN_CONFIG_REQUEST_PARAMETER_ID_ACCEL_AX_CHOICE);
    assert_int_equal(CAN_CONFIG_PARAM_ACCEL_B_Z,
                     ARMPOSE_CAN_CONFIG_REQUEST_PARAMETER_ID_ACCEL_BZ_CHOICE);
    assert_int_equal(CAN_CONFIG_PARAM_COUNT - 1, CAN_CONFIG_PARAM_ACCEL_B_Z);
    assert_int_equal(CAN_CONFIG_OP_START_CALIBRATION,
                     ARMPOSE_CAN_CONFIG_REQUEST_OPERATION_START_CALIBRATION_CHOICE);
    assert_int_equal(CAN_CONFIG_OP_FINISH_CALIBRATION,
                     ARMPOSE_CAN_CONFIG_REQUEST_OPERATION_FINISH_CALIBRATION_CHOICE);
    assert_int_equal(CAN_CONFIG_OP_ACCEPT_CALIBRATION,
                     ARMPOSE_CAN_CONFIG_REQUEST_OPERATION_ACCEPT_CALIBRATION_CHOICE);
    assert_int_equal(CAN_CONFIG_OP_REJECT_CALIBRATION,
                     ARMPOSE_CAN_CONFIG_REQUEST_OPERATION_REJECT_CALIBRATION_CHOICE);
    assert_int_equal(CAN_CONFIG_RESULT_OK, ARMPOSE_CAN_CONFIG_RESPONSE_RESULT_OK_CHOICE);
    assert_int_equal(CAN_CONFIG_RESULT_UNKNOWN_PARAMETER,
                     ARMPOSE_CAN_CONFIG_RESPONSE_RESULT_UNKNOWN_PARAMETER_CHOICE);
    assert_int_equal(CAN_CONFIG_RESULT_OUT_OF_RANGE,
                     ARMPOSE_CAN_CONFIG_RESPONSE_RESULT_OUT_OF_RANGE_CHOICE);
    assert_int_equal(CAN_CONFIG_RESULT_BUSY, ARMPOSE_CAN_CONFIG_RESPONSE_RESULT_BUSY_CHOICE);
    assert_int_equal(CAN_CONFIG_RESULT_STORAGE_ERROR,
                     ARMPOSE_CAN_CONFIG_RESPONSE_RESULT_STORAGE_ERROR_CHOICE);
    assert_int_equal(CAN_CONFIG_RESULT_BAD_REQUEST,
                     ARMPOSE_CAN_CONFIG_RESPONSE_RESULT_BAD_REQUEST_CHOICE);
}

static void test_request_fields(void **state)
{
    (void)state;
    config_link_t link;
    config_link_init(&link);
    hal_can_frame_t frame =
        request_frame(CAN_CONFIG_OP_WRITE, CAN_CONFIG_PARAM_FOREARM_LENGTH, 0.275f, 6);
    can_config_request_t request;
    assert_int_equal(config_link_receive(&link, &frame, &request), CAN_REJECT_NONE);
    assert_int_equal(request.operation, CAN_CONFIG_OP_WRITE);
    assert_int_equal(request.parameter_id, CAN_CONFIG_PARAM_FOREARM_LENGTH);
    assert_true(request.value == 0.275f);
    assert_int_equal(request.counter, 6);
    assert_int_equal(request.result, CAN_CONFIG_RESULT_OK);
}

static void test_screening(void **state)
{
    (void)state;
    /* Unknown operations. */
    assert_int_equal(screened(9, 1, 0.0f), CAN_CONFIG_RESULT_BAD_REQUEST);
    assert_int_equal(screened(15, 1, 0.0f), CAN_CONFIG_RESULT_BAD_REQUEST);
    /* Read and Write need a parameter of the table; 0 is none, 21 is past the end. */
    assert_int_equal(screened(CAN_CONFIG_OP_READ, 0, 0.0f), CAN_CONFIG_RESULT_UNKNOWN_PARAMETER);
    assert_int_equal(screened(CAN_CONFIG_OP_READ, 21, 0.0f), CAN_CONFIG_RESULT_UNKNOWN_PARAMETER);
    assert_int_equal(screened(CAN_CONFIG_OP_READ, 9, 0.0f), CAN_CONFIG_RESULT_OK);
    assert_int_equal(screened(CAN_CONFIG_OP_READ, 20, 0.0f), CAN_CONFIG_RESULT_OK);
    /* The positions take negative values; the older parameters still do not. */
    assert_int_equal(screened(CAN_CONFIG_OP_WRITE, 9, -0.4f), CAN_CONFIG_RESULT_OK);
    assert_int_equal(screened(CAN_CONFIG_OP_WRITE, 17, -60000.0f), CAN_CONFIG_RESULT_OK);
    assert_int_equal(screened(CAN_CONFIG_OP_WRITE, 17, nextafterf(-60000.0f, -INFINITY)),
                     CAN_CONFIG_RESULT_OUT_OF_RANGE);
    assert_int_equal(screened(CAN_CONFIG_OP_WRITE, 3, -0.1f), CAN_CONFIG_RESULT_OUT_OF_RANGE);
    /* The calibration operations ignore parameter and value here (the board checks the
     * duration). */
    assert_int_equal(screened(CAN_CONFIG_OP_START_CALIBRATION, 0, 60.0f), CAN_CONFIG_RESULT_OK);
    assert_int_equal(screened(CAN_CONFIG_OP_REJECT_CALIBRATION, 7, NAN), CAN_CONFIG_RESULT_OK);
    assert_int_equal(screened(CAN_CONFIG_OP_WRITE, 255, 1.0f), CAN_CONFIG_RESULT_UNKNOWN_PARAMETER);
    assert_int_equal(screened(CAN_CONFIG_OP_READ, 1, 0.0f), CAN_CONFIG_RESULT_OK);
    assert_int_equal(screened(CAN_CONFIG_OP_READ, 8, 0.0f), CAN_CONFIG_RESULT_OK);
    /* A read ignores its value. */
    assert_int_equal(screened(CAN_CONFIG_OP_READ, 5, NAN), CAN_CONFIG_RESULT_OK);
    /* Write values: the DBC range 0..60000, edges included; no NaN or infinity. */
    assert_int_equal(screened(CAN_CONFIG_OP_WRITE, 7, 0.0f), CAN_CONFIG_RESULT_OK);
    assert_int_equal(screened(CAN_CONFIG_OP_WRITE, 7, 60000.0f), CAN_CONFIG_RESULT_OK);
    assert_int_equal(screened(CAN_CONFIG_OP_WRITE, 7, nextafterf(60000.0f, INFINITY)),
                     CAN_CONFIG_RESULT_OUT_OF_RANGE);
    assert_int_equal(screened(CAN_CONFIG_OP_WRITE, 7, -1e-30f), CAN_CONFIG_RESULT_OUT_OF_RANGE);
    assert_int_equal(screened(CAN_CONFIG_OP_WRITE, 7, NAN), CAN_CONFIG_RESULT_OUT_OF_RANGE);
    assert_int_equal(screened(CAN_CONFIG_OP_WRITE, 7, INFINITY), CAN_CONFIG_RESULT_OUT_OF_RANGE);
    assert_int_equal(screened(CAN_CONFIG_OP_WRITE, 7, -INFINITY), CAN_CONFIG_RESULT_OUT_OF_RANGE);
    /* The other operations ignore parameter and value. */
    assert_int_equal(screened(CAN_CONFIG_OP_SAVE_TO_FLASH, 0, NAN), CAN_CONFIG_RESULT_OK);
    assert_int_equal(screened(CAN_CONFIG_OP_RESET_FILTER, 200, 0.0f), CAN_CONFIG_RESULT_OK);
    assert_int_equal(screened(CAN_CONFIG_OP_RESTORE_DEFAULTS, 0, -5.0f), CAN_CONFIG_RESULT_OK);
}

static void test_guard(void **state)
{
    (void)state;
    config_link_t link;
    config_link_init(&link);
    can_config_request_t request;
    memset(&request, 0, sizeof request);
    hal_can_frame_t frame = request_frame(CAN_CONFIG_OP_READ, 1, 0.0f, 3);
    assert_int_equal(config_link_receive(&link, &frame, &request), CAN_REJECT_NONE);
    /* The same request again is a duplicate: it must not act twice. */
    request.counter = 99;
    assert_int_equal(config_link_receive(&link, &frame, &request), CAN_REJECT_COUNTER_REPEATED);
    assert_int_equal(request.counter, 99);
    /* Any other counter is a new request. */
    frame = request_frame(CAN_CONFIG_OP_READ, 1, 0.0f, 2);
    assert_int_equal(config_link_receive(&link, &frame, &request), CAN_REJECT_NONE);

    frame = request_frame(CAN_CONFIG_OP_READ, 1, 0.0f, 4);
    frame.data[3] ^= 0x01u;
    assert_int_equal(config_link_receive(&link, &frame, &request), CAN_REJECT_BAD_CRC);
    frame = request_frame(CAN_CONFIG_OP_READ, 1, 0.0f, 4);
    frame.dlc = 4;
    assert_int_equal(config_link_receive(&link, &frame, &request), CAN_REJECT_BAD_DLC);
    frame = request_frame(CAN_CONFIG_OP_READ, 1, 0.0f, 4);
    frame.id = CONFIG_LINK_RESPONSE_ID;
    assert_int_equal(config_link_receive(&link, &frame, &request), CAN_REJECT_UNKNOWN_ID);
}

static void test_response_frame(void **state)
{
    (void)state;
    can_config_request_t request = {CAN_CONFIG_OP_WRITE, CAN_CONFIG_PARAM_POSTURE_RATE, 500.0f, 9,
                                    CAN_CONFIG_RESULT_OK};
    can_config_response_t response =
        config_link_answer(&request, CAN_CONFIG_RESULT_OUT_OF_RANGE, 250.0f);
    assert_int_equal(response.operation, CAN_CONFIG_OP_WRITE);
    assert_int_equal(response.parameter_id, CAN_CONFIG_PARAM_POSTURE_RATE);
    assert_int_equal(response.result, CAN_CONFIG_RESULT_OUT_OF_RANGE);
    assert_int_equal(response.counter, 9);
    assert_true(response.value == 250.0f);

    hal_can_frame_t frame;
    memset(&frame, 0xa5, sizeof frame);
    config_link_encode_response(&response, &frame);
    assert_int_equal(frame.id, 0x081u);
    assert_int_equal(frame.dlc, 8);
    /* Operation in bits 0..3, Result 4..7, ParameterId byte 1, 250.0f = 0x437a0000 in
     * bytes 2..5 (Intel), Counter in byte 6; bits 52..55 are 0. */
    const uint8_t expected[7] = {0x21, 0x05, 0x00, 0x00, 0x7a, 0x43, 0x09};
    assert_memory_equal(frame.data, expected, sizeof expected);
    assert_int_equal(frame.data[7], can_crc8_frame(0x081u, expected));

    /* A bad request's operation is echoed in its 4 bits, its NaN value as it came. */
    can_config_request_t bad = {12, 77, NAN, 15, CAN_CONFIG_RESULT_BAD_REQUEST};
    response = config_link_answer(&bad, CAN_CONFIG_RESULT_BAD_REQUEST, bad.value);
    config_link_encode_response(&response, &frame);
    struct armpose_can_config_response_t m;
    assert_int_equal(armpose_can_config_response_unpack(&m, frame.data, 8), 0);
    assert_int_equal(m.operation, 12);
    assert_int_equal(m.parameter_id, 77);
    assert_int_equal(m.result, CAN_CONFIG_RESULT_BAD_REQUEST);
    assert_true(isnan(m.value));
    assert_int_equal(m.counter, 15);
    assert_true(can_frame_crc_ok(&frame));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_enums_are_the_dbc_tables),
        cmocka_unit_test(test_request_fields),
        cmocka_unit_test(test_screening),
        cmocka_unit_test(test_guard),
        cmocka_unit_test(test_response_frame),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
