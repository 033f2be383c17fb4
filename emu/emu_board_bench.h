/* What one 1 kHz frame of the board loop (firmware/app/app_loop.c) costs on the emulated
 * target, part by part, counted with the instruction counter (emu_counter.h); linked only
 * into the board bench image (armpose_emu_board.c, --adc --bench). The session's
 * ADC mode (replay/app_replay.c) with, per row and in the board's order,
 *   - the robot's two hand pose frames of the row (HandPoseWrist, then HandPoseOrientation,
 *     with the row's counter), built here as scripts/armpose/robot_sim.py builds them and
 *     not counted, through can_receiver_process: decoding and pairing one sample;
 *   - app_step: front end, pose supervision, estimator;
 *   - can_publish_posture and can_publish_status when the step asks for them (the default
 *     rates: every 10th and every 100th frame), so their mean per frame is the amortised
 *     cost.
 * The replayed application still takes the session's pose as it is (app_replay_begin_row)
 * rather than the decoded one, so the posture written is the ADC mode's, row for row.
 *
 * Not counted: the building of the publish structs from the step's result and the transmit
 * queue (app_loop.c's publish_posture, publish_status, queue_frame, feed_mailboxes: static
 * there, so out of reach without the loop and its HAL), app_set_hand_pose, and the CAN
 * driver (hal_can_receive, hal_can_transmit), which QEMU's netduinoplus2 does not model.
 *
 * Each count has the counter's own cost taken out: the instructions two back-to-back reads
 * see (emu_board_counter_overhead). The call of the measured function stays in, as the
 * board pays it too. Frames whose step ran the estimator's global initial fit are left out
 * of every figure, as in the estimator's own bench. */
#ifndef ARMPOSE_EMU_BOARD_BENCH_H
#define ARMPOSE_EMU_BOARD_BENCH_H

#include <stdint.h>

#include "app_replay.h"
#include "can_receiver.h"
#include "emu_stat.h"

typedef enum {
    EMU_BOARD_ROW_OK = 0,
    EMU_BOARD_ROW_POSE_UNSENDABLE, /* not finite, or a wrist beyond the DBC's range */
    EMU_BOARD_ROW_POSE_NOT_TAKEN   /* the receiver rejected a frame or did not pair them */
} emu_board_row_t;

typedef struct {
    can_receiver_t receiver;
    /* The frame check's own history, fed the same frames, for its share of the receive. */
    can_counter_channel_t check_channel[2];
    uint8_t pose_counter;    /* the robot's */
    uint8_t posture_counter; /* the board's, as app_loop.c advances them */
    uint8_t status_counter;
    uint32_t overhead;   /* subtracted from every count */
    uint32_t fit_frames; /* left out: the step ran the global initial fit */
    emu_stat_t app_step;
    emu_stat_t receive;     /* both frames of a sample through can_receiver_process */
    emu_stat_t frame_check; /* can_frame_check of both: identifier, DLC, CRC, counter */
    emu_stat_t decode;      /* hand_pose_decode_wrist + hand_pose_decode_orientation */
    emu_stat_t crc;         /* can_crc8_frame of one received frame */
    emu_stat_t posture;     /* per can_publish_posture call */
    emu_stat_t status;      /* per can_publish_status call */
    emu_stat_t publish;     /* per frame, 0 on a frame that publishes nothing */
    emu_stat_t frame;       /* per frame: app step + receive + publish */
} emu_board_bench_t;

/* Instructions that two back-to-back counter reads count. */
uint32_t emu_board_counter_overhead(void);

void emu_board_bench_init(emu_board_bench_t *bench);
/* One session row in place of app_replay_row (the same calls on the application, so the
 * same *result), with the board's CAN work around the step. */
emu_board_row_t emu_board_bench_row(emu_board_bench_t *bench, app_replay_t *replay,
                                    uint64_t time_us, const uint32_t sums[HAL_ADC_CHANNELS],
                                    vec3_t wrist_m, quat_t hand, app_step_result_t *result);
/* The frame figure, as the sum of the parts' means (so the printed parts add up to it). */
uint64_t emu_board_bench_frame_mean(const emu_board_bench_t *bench);

#endif
