/* The board loop's per-frame cost on the emulated target: see emu_board_bench.h. */
#include "emu_board_bench.h"

#include "app_messages.h"

#include <math.h>
#include <string.h>

#include "generated/armpose_can.h"
#include "can_crc8.h"
#include "can_frame_guard.h"
#include "can_publish.h"
#include "emu_counter.h"
#include "hand_pose_link.h"

enum {
    WRIST_FRAME = 0,
    ORIENTATION_FRAME = 1
};

__attribute__((noinline)) uint32_t emu_board_counter_overhead(void)
{
    uint32_t start = emu_counter_read();
    return emu_counter_read() - start;
}

/* Instructions since start, the counter's own taken out. */
static inline uint32_t counted_since(const emu_board_bench_t *bench, uint32_t start)
{
    return emu_counter_read() - start - bench->overhead;
}

void emu_board_bench_init(emu_board_bench_t *bench)
{
    memset(bench, 0, sizeof *bench);
    can_receiver_init(&bench->receiver);
    can_counter_channel_init(&bench->check_channel[WRIST_FRAME], HAND_POSE_LINK_WRIST_ID,
                             HAND_POSE_LINK_MAX_COUNTER_STEP);
    can_counter_channel_init(&bench->check_channel[ORIENTATION_FRAME],
                             HAND_POSE_LINK_ORIENTATION_ID, HAND_POSE_LINK_MAX_COUNTER_STEP);
    bench->overhead = emu_board_counter_overhead();
}

/* ---------------------------------------------------------------------------------------
 * The robot's side */

static void start_frame(hal_can_frame_t *frame, uint32_t id)
{
    memset(frame, 0, sizeof *frame);
    frame->id = id;
    frame->dlc = CAN_FRAME_DLC;
}

static float unit_clamped(float value)
{
    return value > 1.0f ? 1.0f : value < -1.0f ? -1.0f : value;
}

/* As robot_sim.py: the sign that makes q0 >= 0, since the board rebuilds q0 as the positive
 * root, and q1..q3 of the normalised quaternion (clamped: rounding may leave 1 + ulp). */
static bool robot_frames(vec3_t wrist_m, quat_t hand, uint8_t counter, hal_can_frame_t frames[2])
{
    if (!armpose_can_hand_pose_wrist_wrist_x_is_in_phys_range(wrist_m.x) ||
        !armpose_can_hand_pose_wrist_wrist_y_is_in_phys_range(wrist_m.y) ||
        !armpose_can_hand_pose_wrist_wrist_z_is_in_phys_range(wrist_m.z)) {
        return false;
    }
    float norm = sqrtf(hand.w * hand.w + hand.x * hand.x + hand.y * hand.y + hand.z * hand.z);
    if (!isfinite(norm) || !(norm > 0.0f)) {
        return false;
    }
    float s = (hand.w < 0.0f ? -1.0f : 1.0f) / norm;

    struct armpose_can_hand_pose_wrist_t wrist;
    armpose_can_hand_pose_wrist_init(&wrist);
    wrist.wrist_x = armpose_can_hand_pose_wrist_wrist_x_encode(wrist_m.x);
    wrist.wrist_y = armpose_can_hand_pose_wrist_wrist_y_encode(wrist_m.y);
    wrist.wrist_z = armpose_can_hand_pose_wrist_wrist_z_encode(wrist_m.z);
    wrist.counter = counter;
    start_frame(&frames[WRIST_FRAME], ARMPOSE_CAN_HAND_POSE_WRIST_FRAME_ID);
    (void)armpose_can_hand_pose_wrist_pack(frames[WRIST_FRAME].data, &wrist, CAN_FRAME_DLC);
    can_frame_seal(&frames[WRIST_FRAME]);

    vec3_t q = {unit_clamped(hand.x * s), unit_clamped(hand.y * s), unit_clamped(hand.z * s)};
    struct armpose_can_hand_pose_orientation_t orientation;
    armpose_can_hand_pose_orientation_init(&orientation);
    orientation.hand_q1 = armpose_can_hand_pose_orientation_hand_q1_encode(q.x);
    orientation.hand_q2 = armpose_can_hand_pose_orientation_hand_q2_encode(q.y);
    orientation.hand_q3 = armpose_can_hand_pose_orientation_hand_q3_encode(q.z);
    orientation.counter = counter;
    start_frame(&frames[ORIENTATION_FRAME], ARMPOSE_CAN_HAND_POSE_ORIENTATION_FRAME_ID);
    (void)armpose_can_hand_pose_orientation_pack(frames[ORIENTATION_FRAME].data, &orientation,
                                                 CAN_FRAME_DLC);
    can_frame_seal(&frames[ORIENTATION_FRAME]);
    return true;
}

/* ---------------------------------------------------------------------------------------
 * The board's side */

typedef struct {
    uint32_t whole; /* both frames through the receiver */
    /* Its parts, timed again on their own on the same frames: */
    uint32_t check;  /* both frames */
    uint32_t decode; /* both halves */
    uint32_t crc;    /* one frame's */
} receive_cost_t;

static emu_board_row_t receive_pose(emu_board_bench_t *bench, vec3_t wrist_m, quat_t hand,
                                    receive_cost_t *cost)
{
    hal_can_frame_t frames[2];
    hand_pose_t pose;
    can_config_request_t request;
    uint8_t counter = bench->pose_counter;
    if (!robot_frames(wrist_m, hand, counter, frames)) {
        return EMU_BOARD_ROW_POSE_UNSENDABLE;
    }
    bench->pose_counter = can_counter_next(counter);

    uint32_t start = emu_counter_read();
    can_receiver_event_t first =
        can_receiver_process(&bench->receiver, &frames[WRIST_FRAME], &pose, &request);
    cost->whole = counted_since(bench, start);
    start = emu_counter_read();
    can_receiver_event_t second =
        can_receiver_process(&bench->receiver, &frames[ORIENTATION_FRAME], &pose, &request);
    cost->whole += counted_since(bench, start);
    /* Anything else would time the reject paths instead of the board's normal work. */
    if (first != CAN_RECEIVER_NOTHING || second != CAN_RECEIVER_HAND_POSE ||
        pose.counter != counter || can_reject_counters_frames(&bench->receiver.rejects) != 0u ||
        bench->receiver.rejects.count[CAN_REJECT_ORPHAN_HALF] != 0u) {
        return EMU_BOARD_ROW_POSE_NOT_TAKEN;
    }

    cost->check = 0u;
    for (unsigned i = 0; i < 2u; i++) {
        start = emu_counter_read();
        can_reject_t reject = can_frame_check(&bench->check_channel[i], &frames[i]);
        cost->check += counted_since(bench, start);
        start = emu_counter_read();
        uint8_t crc = can_crc8_frame(frames[i].id, frames[i].data);
        cost->crc = counted_since(bench, start);
        if (reject != CAN_REJECT_NONE || crc != frames[i].data[CAN_FRAME_CRC_BYTE]) {
            return EMU_BOARD_ROW_POSE_NOT_TAKEN;
        }
    }
    vec3_t decoded_wrist;
    quat_t decoded_hand;
    uint8_t wrist_counter, orientation_counter;
    start = emu_counter_read();
    can_reject_t wrist_reject =
        hand_pose_decode_wrist(frames[WRIST_FRAME].data, &decoded_wrist, &wrist_counter);
    cost->decode = counted_since(bench, start);
    start = emu_counter_read();
    can_reject_t orientation_reject = hand_pose_decode_orientation(
        frames[ORIENTATION_FRAME].data, &decoded_hand, &orientation_counter);
    cost->decode += counted_since(bench, start);
    return wrist_reject == CAN_REJECT_NONE && orientation_reject == CAN_REJECT_NONE
               ? EMU_BOARD_ROW_OK
               : EMU_BOARD_ROW_POSE_NOT_TAKEN;
}

/* The encoders' inputs from app_messages, as app_loop.c builds them (not counted);
 * the bus status is all clear, there being no CAN controller to ask. Returns the
 * instructions of the encoders the step asked for; *posture_cost and *status_cost are 0 for
 * one that did not run. */
static uint32_t publish(emu_board_bench_t *bench, const app_t *app, const app_step_result_t *result,
                        uint32_t *posture_cost, uint32_t *status_cost)
{
    *posture_cost = 0u;
    *status_cost = 0u;
    if (result->publish_posture) {
        can_posture_t posture = app_posture_message(result);
        hal_can_frame_t frames[CAN_PUBLISH_POSTURE_FRAMES];
        uint32_t start = emu_counter_read();
        (void)can_publish_posture(&posture, bench->posture_counter, frames);
        *posture_cost = counted_since(bench, start);
        bench->posture_counter = can_counter_next(bench->posture_counter);
    }
    if (result->publish_status) {
        can_status_t status =
            app_status_message(app, result, &bench->receiver.rejects, false, NULL);
        hal_can_frame_t frames[CAN_PUBLISH_STATUS_FRAMES];
        uint32_t start = emu_counter_read();
        (void)can_publish_status(&status, bench->status_counter, frames);
        *status_cost = counted_since(bench, start);
        bench->status_counter = can_counter_next(bench->status_counter);
    }
    return *posture_cost + *status_cost;
}

emu_board_row_t emu_board_bench_row(emu_board_bench_t *bench, app_replay_t *replay,
                                    uint64_t time_us, const uint32_t sums[HAL_ADC_CHANNELS],
                                    vec3_t wrist_m, quat_t hand, app_step_result_t *result)
{
    receive_cost_t receive;
    emu_board_row_t status = receive_pose(bench, wrist_m, hand, &receive);
    if (status != EMU_BOARD_ROW_OK) {
        return status;
    }

    hal_adc_frame_t frame;
    const estimator_t *estimator = &replay->app.estimator;
    app_replay_begin_row(replay, time_us, sums, wrist_m, hand, &frame);
    bool was_started = estimator_started(estimator);
    uint32_t start = emu_counter_read();
    app_step(&replay->app, &frame, result);
    uint32_t step_cost = counted_since(bench, start);
    app_replay_end_row(replay, result);

    uint32_t posture_cost, status_cost;
    uint32_t publish_cost = publish(bench, &replay->app, result, &posture_cost, &status_cost);

    /* Started here, or restarted after a gap and fitted again within the same step. */
    bool fitted = result->estimated && estimator_started(estimator) &&
                  (!was_started || (result->output.flags & ESTIMATOR_FLAG_RESTARTED) != 0u);
    if (fitted) {
        bench->fit_frames++;
        return EMU_BOARD_ROW_OK;
    }
    emu_stat_add(&bench->app_step, step_cost);
    emu_stat_add(&bench->receive, receive.whole);
    emu_stat_add(&bench->frame_check, receive.check);
    emu_stat_add(&bench->decode, receive.decode);
    emu_stat_add(&bench->crc, receive.crc);
    if (result->publish_posture) {
        emu_stat_add(&bench->posture, posture_cost);
    }
    if (result->publish_status) {
        emu_stat_add(&bench->status, status_cost);
    }
    emu_stat_add(&bench->publish, publish_cost);
    emu_stat_add(&bench->frame, step_cost + receive.whole + publish_cost);
    return EMU_BOARD_ROW_OK;
}

uint64_t emu_board_bench_frame_mean(const emu_board_bench_t *bench)
{
    return emu_stat_mean(&bench->app_step) + emu_stat_mean(&bench->receive) +
           emu_stat_mean(&bench->publish);
}
