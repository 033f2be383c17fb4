#include "config_link.h"

#include <string.h>

#include "generated/armpose_can.h"

void config_link_init(config_link_t *link)
{
    can_counter_channel_init(&link->channel, CONFIG_LINK_REQUEST_ID, CONFIG_LINK_MAX_COUNTER_STEP);
}

static uint8_t screen(const struct armpose_can_config_request_t *m)
{
    if (!armpose_can_config_request_operation_is_in_range(m->operation)) {
        return CAN_CONFIG_RESULT_BAD_REQUEST;
    }
    bool addressed = m->operation == CAN_CONFIG_OP_READ || m->operation == CAN_CONFIG_OP_WRITE;
    if (addressed && (m->parameter_id == CAN_CONFIG_PARAM_NONE ||
                      !armpose_can_config_request_parameter_id_is_in_range(m->parameter_id))) {
        return CAN_CONFIG_RESULT_UNKNOWN_PARAMETER;
    }
    /* The range test is false for NaN, so no separate finiteness test. */
    if (m->operation == CAN_CONFIG_OP_WRITE &&
        !armpose_can_config_request_value_is_in_range(m->value)) {
        return CAN_CONFIG_RESULT_OUT_OF_RANGE;
    }
    if (m->operation == CAN_CONFIG_OP_WRITE && m->parameter_id <= CAN_CONFIG_PARAM_POSE_FAULT &&
        armpose_can_config_request_value_decode(m->value) < 0.0f) {
        return CAN_CONFIG_RESULT_OUT_OF_RANGE;
    }
    return CAN_CONFIG_RESULT_OK;
}

can_reject_t config_link_receive(config_link_t *link, const hal_can_frame_t *frame,
                                 can_config_request_t *request)
{
    can_reject_t reject = can_frame_check(&link->channel, frame);
    if (reject != CAN_REJECT_NONE) {
        return reject;
    }
    struct armpose_can_config_request_t m;
    if (armpose_can_config_request_unpack(&m, frame->data, CAN_FRAME_DLC) < 0) {
        return CAN_REJECT_BAD_DLC;
    }
    request->operation = m.operation;
    request->parameter_id = m.parameter_id;
    request->value = armpose_can_config_request_value_decode(m.value);
    request->counter = m.counter;
    request->result = screen(&m);
    return CAN_REJECT_NONE;
}

can_config_response_t config_link_answer(const can_config_request_t *request, uint8_t result,
                                         float value)
{
    can_config_response_t response = {request->operation, request->parameter_id, result, value,
                                      request->counter};
    return response;
}

void config_link_encode_response(const can_config_response_t *response, hal_can_frame_t *frame)
{
    struct armpose_can_config_response_t m;
    armpose_can_config_response_init(&m);
    /* The packer keeps the low bits of each field, as the signal widths say. */
    m.operation = response->operation;
    m.parameter_id = response->parameter_id;
    m.result = response->result;
    m.value = armpose_can_config_response_value_encode(response->value);
    m.counter = response->counter;
    memset(frame, 0, sizeof *frame);
    frame->id = CONFIG_LINK_RESPONSE_ID;
    frame->dlc = CAN_FRAME_DLC;
    (void)armpose_can_config_response_pack(frame->data, &m, CAN_FRAME_DLC);
    can_frame_seal(frame);
}
