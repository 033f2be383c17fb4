#include "hand_pose_link.h"

#include <math.h>

#include "generated/armpose_can.h"

void hand_pose_link_init(hand_pose_link_t *link)
{
    can_counter_channel_init(&link->wrist_channel, HAND_POSE_LINK_WRIST_ID,
                             HAND_POSE_LINK_MAX_COUNTER_STEP);
    can_counter_channel_init(&link->orientation_channel, HAND_POSE_LINK_ORIENTATION_ID,
                             HAND_POSE_LINK_MAX_COUNTER_STEP);
    link->pending = HAND_POSE_HALF_NONE;
    link->pending_counter = 0;
    link->pending_wrist_m = (vec3_t){0.0f, 0.0f, 0.0f};
    link->pending_hand = QUAT_IDENTITY;
}

bool hand_pose_link_reset(hand_pose_link_t *link)
{
    bool dropped = link->pending != HAND_POSE_HALF_NONE;
    link->pending = HAND_POSE_HALF_NONE;
    can_counter_channel_resync(&link->wrist_channel);
    can_counter_channel_resync(&link->orientation_channel);
    return dropped;
}

bool hand_pose_link_handles(uint32_t id)
{
    return id == HAND_POSE_LINK_WRIST_ID || id == HAND_POSE_LINK_ORIENTATION_ID;
}

can_reject_t hand_pose_decode_wrist(const uint8_t data[HAL_CAN_MAX_DLC], vec3_t *wrist_m,
                                    uint8_t *counter)
{
    struct armpose_can_hand_pose_wrist_t m;
    if (armpose_can_hand_pose_wrist_unpack(&m, data, CAN_FRAME_DLC) < 0) {
        return CAN_REJECT_BAD_DLC;
    }
    if (!armpose_can_hand_pose_wrist_wrist_x_is_in_range(m.wrist_x) ||
        !armpose_can_hand_pose_wrist_wrist_y_is_in_range(m.wrist_y) ||
        !armpose_can_hand_pose_wrist_wrist_z_is_in_range(m.wrist_z)) {
        return CAN_REJECT_OUT_OF_RANGE;
    }
    *wrist_m = (vec3_t){armpose_can_hand_pose_wrist_wrist_x_decode(m.wrist_x),
                        armpose_can_hand_pose_wrist_wrist_y_decode(m.wrist_y),
                        armpose_can_hand_pose_wrist_wrist_z_decode(m.wrist_z)};
    *counter = m.counter;
    return CAN_REJECT_NONE;
}

can_reject_t hand_pose_decode_orientation(const uint8_t data[HAL_CAN_MAX_DLC], quat_t *hand,
                                          uint8_t *counter)
{
    struct armpose_can_hand_pose_orientation_t m;
    if (armpose_can_hand_pose_orientation_unpack(&m, data, CAN_FRAME_DLC) < 0) {
        return CAN_REJECT_BAD_DLC;
    }
    if (!armpose_can_hand_pose_orientation_hand_q1_is_in_range(m.hand_q1) ||
        !armpose_can_hand_pose_orientation_hand_q2_is_in_range(m.hand_q2) ||
        !armpose_can_hand_pose_orientation_hand_q3_is_in_range(m.hand_q3)) {
        return CAN_REJECT_OUT_OF_RANGE;
    }
    /* Each square is below 2^30 and the sum below 2^32: exact, no float tolerance to argue. */
    int32_t r1 = m.hand_q1, r2 = m.hand_q2, r3 = m.hand_q3;
    uint32_t sum = (uint32_t)(r1 * r1) + (uint32_t)(r2 * r2) + (uint32_t)(r3 * r3);
    const uint32_t full =
        (uint32_t)HAND_POSE_LINK_QUAT_FULL_SCALE * (uint32_t)HAND_POSE_LINK_QUAT_FULL_SCALE;
    if (sum > full + HAND_POSE_LINK_QUAT_TOLERANCE) {
        return CAN_REJECT_OUT_OF_RANGE;
    }
    /* q = (sqrt(full - sum), r) / 32767 has norm 1 exactly in reals; past full, q0 = 0 and
     * the vector part is scaled back to unit length. */
    float w = 0.0f;
    float norm = (float)HAND_POSE_LINK_QUAT_FULL_SCALE;
    if (sum <= full) {
        w = sqrtf((float)(full - sum));
    } else {
        norm = sqrtf((float)sum);
    }
    *hand = (quat_t){w / norm, (float)r1 / norm, (float)r2 / norm, (float)r3 / norm};
    *counter = m.counter;
    return CAN_REJECT_NONE;
}

hand_pose_link_result_t hand_pose_link_receive(hand_pose_link_t *link, const hal_can_frame_t *frame,
                                               hand_pose_t *pose)
{
    hand_pose_link_result_t result = {CAN_REJECT_NONE, false, false};
    hand_pose_half_t half;
    can_counter_channel_t *channel;
    if (frame->id == HAND_POSE_LINK_WRIST_ID) {
        half = HAND_POSE_HALF_WRIST;
        channel = &link->wrist_channel;
    } else if (frame->id == HAND_POSE_LINK_ORIENTATION_ID) {
        half = HAND_POSE_HALF_ORIENTATION;
        channel = &link->orientation_channel;
    } else {
        result.reject = CAN_REJECT_UNKNOWN_ID;
        return result;
    }
    result.reject = can_frame_check(channel, frame);
    if (result.reject != CAN_REJECT_NONE) {
        return result;
    }
    vec3_t wrist_m = {0.0f, 0.0f, 0.0f};
    quat_t hand = QUAT_IDENTITY;
    uint8_t counter = 0;
    result.reject = half == HAND_POSE_HALF_WRIST
                        ? hand_pose_decode_wrist(frame->data, &wrist_m, &counter)
                        : hand_pose_decode_orientation(frame->data, &hand, &counter);
    if (result.reject != CAN_REJECT_NONE) {
        return result;
    }

    if (link->pending != HAND_POSE_HALF_NONE && link->pending != half &&
        link->pending_counter == counter) {
        pose->wrist_m = half == HAND_POSE_HALF_WRIST ? wrist_m : link->pending_wrist_m;
        pose->hand = half == HAND_POSE_HALF_ORIENTATION ? hand : link->pending_hand;
        pose->counter = counter;
        link->pending = HAND_POSE_HALF_NONE;
        result.pose_ready = true;
        return result;
    }
    result.orphan_dropped = link->pending != HAND_POSE_HALF_NONE;
    link->pending = half;
    link->pending_counter = counter;
    if (half == HAND_POSE_HALF_WRIST) {
        link->pending_wrist_m = wrist_m;
    } else {
        link->pending_hand = hand;
    }
    return result;
}
