/* The board bench image of armpose-emu (emu_replay.h): the plain image's firmware objects and
 * emu_board_bench.c, so that --adc --bench prints what one 1 kHz frame of the board loop
 * costs, part by part (app_step, the hand pose received over CAN, the posture and status
 * published at their rates) and their sum, and writes the posture file --adc writes. An image
 * of its own so that the plain one, its step counts and memory figures, stay as they are
 * without the bench's code. */
#include <stdbool.h>
#include <stdint.h>

#include "emu_board_bench.h"
#include "emu_figure.h"
#include "emu_replay.h"
#include "emu_step_replay.h"
#include "number_text.h"
#include "semihosting.h"

static emu_board_bench_t board_bench;

static void start_board_bench(void)
{
    emu_board_bench_init(&board_bench);
}

/* The board's CAN work around each step, every part counted. */
static bool board_row(const session_stream_t *session, app_replay_t *app,
                      const session_values_t *row, app_step_result_t *result)
{
    emu_board_row_t taken = emu_board_bench_row(&board_bench, app, row->time_us, row->adc,
                                                session_wrist(row), session_hand(row), result);
    if (taken != EMU_BOARD_ROW_OK) {
        /* Counting on would time the reject paths, not the board's normal frame. */
        emu_replay_error(session->name,
                         taken == EMU_BOARD_ROW_POSE_UNSENDABLE
                             ? ": a hand pose the CAN frames cannot carry (--bench)"
                             : ": the CAN receiver did not take a hand pose whole (--bench)",
                         NULL);
        return false;
    }
    return true;
}

/* value / 100 with two decimals: "12.34". */
static void put_hundredths(uint64_t value)
{
    char whole[24];
    char decimals[4] = {'.', (char)('0' + value / 10u % 10u), (char)('0' + value % 10u), '\0'};
    whole[number_text_format_unsigned(whole, value / 100u)] = '\0';
    sh_puts_stdout(whole);
    sh_puts_stdout(decimals);
}

/* The core's cycles per frame: 168 MHz at 1 kHz. */
#define CORE_CYCLES_PER_FRAME 168000u

static void print_board_bench(void)
{
    const emu_board_bench_t *b = &board_bench;
    uint64_t frame = emu_board_bench_frame_mean(b);
    emu_figure(EMU_FIGURE_PREFIX "app_step_instructions_mean", (int64_t)emu_stat_mean(&b->app_step),
               "instructions (app_step: front end, pose supervision, estimator; --adc)");
    emu_figure(EMU_FIGURE_PREFIX "app_step_instructions_max", b->app_step.max, "instructions");
    emu_figure(EMU_FIGURE_PREFIX "app_steps_measured", b->app_step.count,
               "frames (every frame but the global fit's)");
    emu_figure(EMU_FIGURE_PREFIX "can_receive_pose_instructions_mean",
               (int64_t)emu_stat_mean(&b->receive),
               "instructions (can_receiver_process: HandPoseWrist + HandPoseOrientation of a"
               " sample, decoded and paired)");
    emu_figure(EMU_FIGURE_PREFIX "can_receive_pose_instructions_max", b->receive.max,
               "instructions");
    emu_figure(EMU_FIGURE_PREFIX "can_receive_frame_check_instructions_mean",
               (int64_t)emu_stat_mean(&b->frame_check),
               "instructions (of which can_frame_check, both frames: id, DLC, CRC-8, counter)");
    emu_figure(EMU_FIGURE_PREFIX "can_receive_decode_instructions_mean",
               (int64_t)emu_stat_mean(&b->decode),
               "instructions (of which hand_pose_decode_wrist + hand_pose_decode_orientation)");
    emu_figure(EMU_FIGURE_PREFIX "can_crc8_frame_instructions_mean",
               (int64_t)emu_stat_mean(&b->crc),
               "instructions (can_crc8_frame, one frame: in every check and every seal)");
    emu_figure(EMU_FIGURE_PREFIX "can_publish_posture_instructions_mean",
               (int64_t)emu_stat_mean(&b->posture),
               "instructions (can_publish_posture: 5 frames, per call)");
    emu_figure(EMU_FIGURE_PREFIX "can_publish_status_instructions_mean",
               (int64_t)emu_stat_mean(&b->status),
               "instructions (can_publish_status: 3 frames, per call)");
    emu_figure(EMU_FIGURE_PREFIX "can_publish_instructions_per_frame_mean",
               (int64_t)emu_stat_mean(&b->publish),
               "instructions (both, amortised at the default rates, posture every 10th frame,"
               " status every 100th; queue and CAN driver not counted)");
    emu_figure(EMU_FIGURE_PREFIX "board_frame_instructions_mean", (int64_t)frame,
               "instructions (app step + pose receive + publish, the sum of the three means)");
    emu_figure(EMU_FIGURE_PREFIX "board_frame_instructions_max", b->frame.max,
               "instructions (the worst single frame)");
    sh_puts_stdout(EMU_FIGURE_PREFIX "board_frame_core_percent: ");
    put_hundredths((frame * 10000u + CORE_CYCLES_PER_FRAME / 2u) / CORE_CYCLES_PER_FRAME);
    sh_puts_stdout(" % (of a 168 MHz core at 1 kHz, 168,000 cycles a frame, at one"
                   " instruction per cycle)\n");
    emu_figure(EMU_FIGURE_PREFIX "counter_overhead", b->overhead,
               "instructions per count (two back-to-back reads; subtracted)");
}

int main(void)
{
    static const emu_replay_image_t image = {
        .si_mode = SESSION_MODE_SI,
        .replay_si = emu_step_replay,
        .print_si_bench = emu_step_print_bench,
        .start_adc_bench = start_board_bench,
        .adc_bench_row = board_row,
        .print_adc_bench = print_board_bench,
    };
    return emu_replay_main(&image);
}
