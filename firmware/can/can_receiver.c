#include "can_receiver.h"

void can_receiver_init(can_receiver_t *receiver)
{
    hand_pose_link_init(&receiver->hand_pose);
    config_link_init(&receiver->config);
    can_reject_counters_clear(&receiver->rejects);
}

void can_receiver_filters(hal_can_filter_t filters[CAN_RECEIVER_FILTERS])
{
    filters[0] = (hal_can_filter_t){HAND_POSE_LINK_WRIST_ID, HAL_CAN_STANDARD_ID_MASK};
    filters[1] = (hal_can_filter_t){HAND_POSE_LINK_ORIENTATION_ID, HAL_CAN_STANDARD_ID_MASK};
    filters[2] = (hal_can_filter_t){CONFIG_LINK_REQUEST_ID, HAL_CAN_STANDARD_ID_MASK};
}

can_receiver_event_t can_receiver_process(can_receiver_t *receiver, const hal_can_frame_t *frame,
                                          hand_pose_t *pose, can_config_request_t *request)
{
    if (hand_pose_link_handles(frame->id)) {
        hand_pose_link_result_t result = hand_pose_link_receive(&receiver->hand_pose, frame, pose);
        can_reject_counters_add(&receiver->rejects, result.reject);
        if (result.orphan_dropped) {
            can_reject_counters_add(&receiver->rejects, CAN_REJECT_ORPHAN_HALF);
        }
        return result.pose_ready ? CAN_RECEIVER_HAND_POSE : CAN_RECEIVER_NOTHING;
    }
    if (frame->id == CONFIG_LINK_REQUEST_ID) {
        can_reject_t reject = config_link_receive(&receiver->config, frame, request);
        can_reject_counters_add(&receiver->rejects, reject);
        return reject == CAN_REJECT_NONE ? CAN_RECEIVER_CONFIG_REQUEST : CAN_RECEIVER_NOTHING;
    }
    /* The filters keep these out on the board; a host or a misconfigured filter may not. */
    can_reject_counters_add(&receiver->rejects, CAN_REJECT_UNKNOWN_ID);
    return CAN_RECEIVER_NOTHING;
}

void can_receiver_pose_timeout(can_receiver_t *receiver)
{
    if (hand_pose_link_reset(&receiver->hand_pose)) {
        can_reject_counters_add(&receiver->rejects, CAN_REJECT_ORPHAN_HALF);
    }
}
