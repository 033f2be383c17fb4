/* Everything the board receives over CAN, in one call per frame: routes the hand pose
 * halves and configuration requests to their links and counts every reject by reason.
 *
 * Portable C99, no allocation, no globals: the caller owns the state. */
#ifndef ARMPOSE_CAN_RECEIVER_H
#define ARMPOSE_CAN_RECEIVER_H

#include <stdint.h>

#include "can_frame_guard.h"
#include "config_link.h"
#include "hal_can.h"
#include "hand_pose_link.h"

#define CAN_RECEIVER_FILTERS 3u /* one exact-match filter per received identifier */

typedef enum {
    CAN_RECEIVER_NOTHING = 0,   /* rejected, or half a pose still waiting */
    CAN_RECEIVER_HAND_POSE,     /* *pose is new */
    CAN_RECEIVER_CONFIG_REQUEST /* *request is new: act on it (or not) and answer */
} can_receiver_event_t;

typedef struct {
    hand_pose_link_t hand_pose;
    config_link_t config;
    can_reject_counters_t rejects; /* ORPHAN_HALF counts incomplete hand poses */
} can_receiver_t;

void can_receiver_init(can_receiver_t *receiver);
/* The HAL acceptance filters for the identifiers above (hal_can_start). */
void can_receiver_filters(hal_can_filter_t filters[CAN_RECEIVER_FILTERS]);
can_receiver_event_t can_receiver_process(can_receiver_t *receiver, const hal_can_frame_t *frame,
                                          hand_pose_t *pose, can_config_request_t *request);
/* After a pose timeout: the waiting half (counted as an orphan) and the counter history of
 * the hand pose go, so that a restarted robot is taken from its first frame. */
void can_receiver_pose_timeout(can_receiver_t *receiver);

#endif
