/* The robot's hand pose from CAN: HandPoseWrist (0x100) and HandPoseOrientation (0x101),
 * decoded, range-checked and paired by counter (firmware/can/armpose.dbc).
 *
 * A pose is complete when both halves with the same counter have arrived, in either order.
 * One half waits at a time: a half of another counter, or a second half of the same kind,
 * drops the waiting one as an orphan (its partner was lost) and waits in its place. Only a
 * frame that passed every check takes part in the pairing.
 *
 * Orientation: q1..q3 arrive at 1/32767; q0 >= 0 is rebuilt as sqrt(1 - |q_v|^2). The sum
 * r1^2 + r2^2 + r3^2 of the raw components is checked exactly in integers: the rounding of
 * a unit quaternion's components (|r_i - 32767 q_i| <= 1/2) can raise it to at most
 * 32767^2 + 32767 (|q1| + |q2| + |q3|) + 3/4 <= 32767^2 + 32767 sqrt(3) + 3/4, so up to
 * 32767^2 + HAND_POSE_LINK_QUAT_TOLERANCE is a unit quaternion with q0 = 0 (renormalised)
 * and anything above is no rotation at all.
 *
 * Portable C99, no allocation, no globals: the caller owns the state. */
#ifndef ARMPOSE_HAND_POSE_LINK_H
#define ARMPOSE_HAND_POSE_LINK_H

#include <stdbool.h>
#include <stdint.h>

#include "can_frame_guard.h"
#include "armpose/check_result.h"
#include "hal_can.h"
#include "armpose/quaternion.h"

#define HAND_POSE_LINK_WRIST_ID 0x100u
#define HAND_POSE_LINK_ORIENTATION_ID 0x101u
/* Counter steps 1..7 pass: up to six lost frames in a row; 8..15 read as going backwards. */
#define HAND_POSE_LINK_MAX_COUNTER_STEP 7u
#define HAND_POSE_LINK_QUAT_FULL_SCALE 32767
#define HAND_POSE_LINK_QUAT_TOLERANCE 56755u /* ceil(32767 sqrt(3) + 3/4) */

typedef struct {
    vec3_t wrist_m;  /* base frame */
    quat_t hand;     /* handle orientation, base frame: unit, w >= 0 */
    uint8_t counter; /* shared by both halves */
} hand_pose_t;

typedef enum {
    HAND_POSE_HALF_NONE = 0,
    HAND_POSE_HALF_WRIST,
    HAND_POSE_HALF_ORIENTATION
} hand_pose_half_t;

typedef struct {
    can_counter_channel_t wrist_channel;
    can_counter_channel_t orientation_channel;
    hand_pose_half_t pending; /* the half waiting for its partner */
    uint8_t pending_counter;
    vec3_t pending_wrist_m;
    quat_t pending_hand;
} hand_pose_link_t;

typedef struct {
    can_reject_t reject; /* why the frame was dropped; CAN_REJECT_NONE: taken */
    bool orphan_dropped; /* a waiting half was dropped, to count as ORPHAN_HALF */
    bool pose_ready;     /* *pose holds a new complete pose */
} hand_pose_link_result_t;

void hand_pose_link_init(hand_pose_link_t *link);
/* Forget the waiting half and take the next counters as they come (after a pose timeout,
 * or a robot restart). True when a half was waiting: an orphan to count. */
bool hand_pose_link_reset(hand_pose_link_t *link);
bool hand_pose_link_handles(uint32_t id);

/* One received frame. *pose is written only when the result's pose_ready is set. */
hand_pose_link_result_t hand_pose_link_receive(hand_pose_link_t *link, const hal_can_frame_t *frame,
                                               hand_pose_t *pose);

/* The signal checks of one half's 8 data bytes, without CRC, counter or pairing:
 * CAN_REJECT_OUT_OF_RANGE for a component outside its DBC range (raw -32768) or an
 * orientation whose vector part is longer than a unit quaternion's can be. */
ARMPOSE_CHECK_RESULT
can_reject_t hand_pose_decode_wrist(const uint8_t data[HAL_CAN_MAX_DLC], vec3_t *wrist_m,
                                    uint8_t *counter);
ARMPOSE_CHECK_RESULT
can_reject_t hand_pose_decode_orientation(const uint8_t data[HAL_CAN_MAX_DLC], quat_t *hand,
                                          uint8_t *counter);

#endif
