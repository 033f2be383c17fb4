/* The board loop over fake HAL backends: boot from storage, the robot's pose over CAN, the
 * posture and status frames out (never waiting on full mailboxes), configuration requests
 * and the fault LED. */
#include "test_support.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "adc_encode.h"
#include "app_loop.h"
#include "armpose/arm_kinematics.h"
#include "calibration_link.h"
#include "generated/armpose_can.h"
#include "can_frame_guard.h"
#include "can_publish.h"
#include "config_link.h"
#include "fake_hal_board.h"
#include "fake_hal_storage.h"
#include "settings_store.h"

#define DEG 0.01745329251994329577f

static const float resting_theta[7] = {20.0f * DEG, 45.0f * DEG, 10.0f * DEG, 5.0f * DEG,
                                       10.0f * DEG, 40.0f * DEG, -10.0f * DEG};

typedef struct {
    app_loop_t loop;
    arm_pose_t pose;
    estimator_sample_t reading;
    uint8_t pose_counter;
    uint8_t request_counter;
    uint32_t sequence;
    uint32_t sent_before; /* fake_board.tx_count when the last check started */
} fixture_t;

static int setup(void **state)
{
    fake_board_reset();
    fake_storage_reset();
    fixture_t *f = calloc(1, sizeof *f);
    assert_non_null(f);
    test_resting_arm_t arm = test_resting_arm(resting_theta);
    f->pose = arm.pose;
    f->reading = arm.reading;
    *state = f;
    return 0;
}

static int teardown(void **state)
{
    free(*state);
    return 0;
}

static void put_int16(uint8_t *data, float value, float scale)
{
    int16_t raw = (int16_t)lroundf(value / scale);
    data[0] = (uint8_t)((uint16_t)raw & 0xffu);
    data[1] = (uint8_t)((uint16_t)raw >> 8);
}

/* The robot's two hand pose frames for the resting arm. */
static void robot_sends_pose(fixture_t *f)
{
    hal_can_frame_t wrist = {.id = 0x100u, .dlc = 8u};
    hal_can_frame_t orientation = {.id = 0x101u, .dlc = 8u};
    put_int16(&wrist.data[0], f->pose.wrist_m.x, 5e-5f);
    put_int16(&wrist.data[2], f->pose.wrist_m.y, 5e-5f);
    put_int16(&wrist.data[4], f->pose.wrist_m.z, 5e-5f);
    quat_t q = f->pose.qh;
    if (q.w < 0.0f) { /* the protocol sends the hemisphere with q0 >= 0 */
        q = (quat_t){-q.w, -q.x, -q.y, -q.z};
    }
    put_int16(&orientation.data[0], q.x, 1.0f / 32767.0f);
    put_int16(&orientation.data[2], q.y, 1.0f / 32767.0f);
    put_int16(&orientation.data[4], q.z, 1.0f / 32767.0f);
    f->pose_counter = (uint8_t)((f->pose_counter + 1u) & 0x0fu);
    wrist.data[6] = orientation.data[6] = f->pose_counter;
    can_frame_seal(&wrist);
    can_frame_seal(&orientation);
    fake_board_receive(&wrist);
    fake_board_receive(&orientation);
}

/* One millisecond: the poses (if the robot is there), the ADC frame, a poll, and the bus
 * sending whatever was in the mailboxes. */
static void millisecond(fixture_t *f, bool robot)
{
    fake_board.now_us += 1000u;
    if (robot) {
        robot_sends_pose(f);
    }
    fake_board.frame = (hal_adc_frame_t){.sequence = ++f->sequence, .time_us = fake_board.now_us};
    test_adc_encode(&f->reading, 4u, f->sequence & 1u, fake_board.frame.sums);
    fake_board.frame_pending = true;
    fake_board.tx_room = 3u;
    assert_true(app_loop_poll(&f->loop));
    fake_board.tx_room = 3u;
    (void)app_loop_poll(&f->loop); /* the loop keeps feeding mailboxes between frames */
    fake_board.tx_room = 3u;
    (void)app_loop_poll(&f->loop);
    fake_board.tx_room = 3u;
}

static uint32_t sent_with_id(uint32_t first, uint32_t id)
{
    uint32_t n = 0;
    for (uint32_t i = first; i < fake_board.tx_count; i++) {
        n += fake_board.tx[i].id == id;
    }
    return n;
}

static const hal_can_frame_t *last_sent(uint32_t id)
{
    for (uint32_t i = fake_board.tx_count; i-- > 0;) {
        if (fake_board.tx[i].id == id) {
            return &fake_board.tx[i];
        }
    }
    fail_msg("no frame 0x%03x sent", (unsigned)id);
    return NULL;
}

static can_config_response_t request(fixture_t *f, uint8_t operation, uint8_t parameter,
                                     float value)
{
    hal_can_frame_t frame = {.id = CONFIG_LINK_REQUEST_ID, .dlc = 8u};
    f->request_counter = (uint8_t)((f->request_counter + 1u) & 0x0fu);
    frame.data[0] = operation;
    frame.data[1] = parameter;
    memcpy(&frame.data[2], &value, 4); /* little-endian IEEE float, as the DBC says */
    frame.data[6] = f->request_counter;
    can_frame_seal(&frame);
    uint32_t before = fake_board.tx_count;
    fake_board_receive(&frame);
    fake_board.tx_room = 3u;
    (void)app_loop_poll(&f->loop);
    assert_int_equal(sent_with_id(before, CONFIG_LINK_RESPONSE_ID), 1);
    const hal_can_frame_t *answer = last_sent(CONFIG_LINK_RESPONSE_ID);
    assert_true(can_frame_crc_ok(answer));
    can_config_response_t response = {
        .operation = (uint8_t)(answer->data[0] & 0x0fu),
        .result = (uint8_t)(answer->data[0] >> 4),
        .parameter_id = answer->data[1],
        .counter = (uint8_t)(answer->data[6] & 0x0fu),
    };
    memcpy(&response.value, &answer->data[2], 4);
    assert_int_equal(response.counter, f->request_counter);
    assert_int_equal(response.operation, operation);
    return response;
}

static void test_boot_brings_the_board_up(void **state)
{
    fixture_t *f = *state;
    assert_int_equal(app_loop_boot(&f->loop), APP_LOOP_BOOT_OK);
    assert_int_equal(f->loop.settings_source, SETTINGS_SOURCE_DEFAULTS_EMPTY);
    assert_true(fake_board.can_started);
    assert_int_equal(fake_board.can_bitrate, 1000000);
    assert_int_equal(fake_board.can_filter_count, 3);
    assert_int_equal(fake_board.can_filters[0].id, 0x100);
    assert_int_equal(fake_board.can_filters[1].id, 0x101);
    assert_int_equal(fake_board.can_filters[2].id, 0x080);
    assert_int_equal(fake_board.can_filters[0].mask, 0x7ff);
    assert_int_equal(fake_board.watchdog_timeout_ms, 1000);
    assert_int_equal(fake_board.frame_rate_hz, 1000);
    assert_int_equal(fake_board.oversample, 4);
    assert_false(fake_board.fault_led);
    assert_int_equal(f->loop.app.state, APP_STATE_WAITING_POSE);
    /* Nothing to do: no frame, nothing sent. */
    assert_false(app_loop_poll(&f->loop));
    assert_int_equal(fake_board.tx_count, 0);
}

static void test_clock_failure_still_runs_with_the_led_on(void **state)
{
    fixture_t *f = *state;
    fake_board.board_init_result = HAL_ERROR_HARDWARE;
    assert_int_equal(app_loop_boot(&f->loop), APP_LOOP_BOOT_CLOCK);
    assert_true(fake_board.fault_led);
    millisecond(f, true);
    assert_true(fake_board.fault_led);
    assert_int_equal(f->loop.app.state, APP_STATE_INITIALISING);
}

static void test_tracks_and_publishes(void **state)
{
    fixture_t *f = *state;
    app_loop_boot(&f->loop);
    for (int i = 0; i < 1100; i++) {
        millisecond(f, true);
    }
    assert_int_equal(f->loop.app.state, APP_STATE_TRACKING);
    assert_int_equal(f->loop.app.counters.poses_received, 1100);
    assert_int_equal(f->loop.counters.tx_dropped, 0);
    assert_int_equal(fake_board.watchdog_kicks, 1100);
    /* 100 Hz posture from the first frame (frames 1, 11, ..., 1091), 10 Hz status. */
    for (uint32_t id = 0x180; id <= 0x184; id++) {
        assert_int_equal(sent_with_id(0, id), 110);
    }
    for (uint32_t id = 0x190; id <= 0x192; id++) {
        assert_int_equal(sent_with_id(0, id), 11);
    }
    /* The last posture sample: the five frames share a counter; the angles are the
     * estimator's at 0.01 deg. */
    const hal_can_frame_t *angles = last_sent(0x182);
    for (uint32_t id = 0x180; id <= 0x184; id++) {
        assert_int_equal(can_frame_counter(last_sent(id)), can_frame_counter(angles));
        assert_true(can_frame_crc_ok(last_sent(id)));
    }
    struct armpose_can_posture_angles123_t decoded;
    assert_int_equal(armpose_can_posture_angles123_unpack(&decoded, angles->data, 8), 0);
    float theta1_deg = armpose_can_posture_angles123_theta1_decode(decoded.theta1);
    assert_near(theta1_deg, 20.0f, 0.1f);
    const hal_can_frame_t *flags = last_sent(0x184);
    assert_int_equal(flags->data[4] & 0x0fu, APP_STATE_TRACKING);
}

static void test_full_mailboxes_never_block_and_drops_are_counted(void **state)
{
    fixture_t *f = *state;
    app_loop_boot(&f->loop);
    /* The bus is jammed (a stuck dominant bit, a missing terminator): nothing leaves. */
    for (int i = 0; i < 30; i++) {
        fake_board.now_us += 1000u;
        robot_sends_pose(f);
        fake_board.frame =
            (hal_adc_frame_t){.sequence = ++f->sequence, .time_us = fake_board.now_us};
        test_adc_encode(&f->reading, 4u, f->sequence & 1u, fake_board.frame.sums);
        fake_board.frame_pending = true;
        fake_board.tx_room = 0u;
        assert_true(app_loop_poll(&f->loop));
    }
    /* Frame 1 queued a posture sample and a status cycle (8 frames), frame 11 a sample (13);
     * frame 21's sample did not fit the 16: the queue was flushed for it, newest data first. */
    assert_int_equal(fake_board.tx_count, 0);
    assert_int_equal(f->loop.tx_count, CAN_PUBLISH_POSTURE_FRAMES);
    assert_int_equal(f->loop.counters.tx_dropped, 13);
    assert_int_equal(f->loop.app.counters.frames, 30);
    /* The bus recovers: the newest sample goes out whole, in order. */
    fake_board.tx_room = 64u;
    (void)app_loop_poll(&f->loop);
    assert_int_equal(fake_board.tx_count, CAN_PUBLISH_POSTURE_FRAMES);
    for (uint32_t i = 0; i < CAN_PUBLISH_POSTURE_FRAMES; i++) {
        assert_int_equal(fake_board.tx[i].id, 0x180 + i);
        assert_int_equal(can_frame_counter(&fake_board.tx[i]), 2); /* the third sample */
    }
}

static void test_saves_are_rate_limited(void **state)
{
    fixture_t *f = *state;
    app_loop_boot(&f->loop);
    assert_int_equal(request(f, CAN_CONFIG_OP_SAVE_TO_FLASH, 0u, 0.0f).result,
                     CAN_CONFIG_RESULT_OK);
    assert_int_equal(request(f, CAN_CONFIG_OP_SAVE_TO_FLASH, 0u, 0.0f).result,
                     CAN_CONFIG_RESULT_BUSY);
    fake_board.now_us += APP_LOOP_SAVE_INTERVAL_US;
    assert_int_equal(request(f, CAN_CONFIG_OP_SAVE_TO_FLASH, 0u, 0.0f).result,
                     CAN_CONFIG_RESULT_OK);
    assert_int_equal(fake_storage.erases, 2);
}

static void test_configuration_requests(void **state)
{
    fixture_t *f = *state;
    app_loop_boot(&f->loop);
    can_config_response_t r = request(f, CAN_CONFIG_OP_READ, CAN_CONFIG_PARAM_FOREARM_LENGTH, 0.0f);
    assert_int_equal(r.result, CAN_CONFIG_RESULT_OK);
    assert_true(r.value == 0.27f);
    r = request(f, CAN_CONFIG_OP_WRITE, CAN_CONFIG_PARAM_UPPER_ARM_LENGTH, 0.31f);
    assert_int_equal(r.result, CAN_CONFIG_RESULT_OK);
    assert_true(r.value == 0.31f);
    assert_true(f->loop.app.settings.upper_arm_m == 0.31f);
    /* Refused writes answer why and change nothing. */
    r = request(f, CAN_CONFIG_OP_WRITE, CAN_CONFIG_PARAM_ACCEL_B_DISTANCE, 0.10f); /* = d_A */
    assert_int_equal(r.result, CAN_CONFIG_RESULT_OUT_OF_RANGE);
    assert_true(r.value == 0.22f);
    r = request(f, CAN_CONFIG_OP_WRITE, CAN_CONFIG_PARAM_POSTURE_RATE, 500.0f);
    assert_int_equal(r.result, CAN_CONFIG_RESULT_OUT_OF_RANGE); /* beyond the bus budget */
    r = request(f, CAN_CONFIG_OP_WRITE, 42u, 1.0f);
    assert_int_equal(r.result, CAN_CONFIG_RESULT_UNKNOWN_PARAMETER);
    r = request(f, 9u, 0u, 0.0f);
    assert_int_equal(r.result, CAN_CONFIG_RESULT_BAD_REQUEST);

    /* Saved while no patient is tracked; found again at the next boot. */
    r = request(f, CAN_CONFIG_OP_SAVE_TO_FLASH, 0u, 0.0f);
    assert_int_equal(r.result, CAN_CONFIG_RESULT_OK);
    assert_int_equal(f->loop.counters.config_saves, 1);
    app_loop_boot(&f->loop);
    assert_int_equal(f->loop.settings_source, SETTINGS_SOURCE_FLASH);
    assert_true(f->loop.app.settings.upper_arm_m == 0.31f);

    /* While tracking, a save would stall the core for a flash erase: refused. */
    for (int i = 0; i < 1100; i++) {
        millisecond(f, true);
    }
    assert_int_equal(f->loop.app.state, APP_STATE_TRACKING);
    r = request(f, CAN_CONFIG_OP_SAVE_TO_FLASH, 0u, 0.0f);
    assert_int_equal(r.result, CAN_CONFIG_RESULT_BUSY);
    /* A rate change keeps tracking; a reset restarts. */
    r = request(f, CAN_CONFIG_OP_WRITE, CAN_CONFIG_PARAM_POSTURE_RATE, 50.0f);
    assert_int_equal(r.result, CAN_CONFIG_RESULT_OK);
    millisecond(f, true);
    assert_int_equal(f->loop.app.state, APP_STATE_TRACKING);
    r = request(f, CAN_CONFIG_OP_RESET_FILTER, 0u, 0.0f);
    assert_int_equal(r.result, CAN_CONFIG_RESULT_OK);
    millisecond(f, true);
    assert_int_equal(f->loop.app.state, APP_STATE_INITIALISING);
    r = request(f, CAN_CONFIG_OP_RESTORE_DEFAULTS, 0u, 0.0f);
    assert_int_equal(r.result, CAN_CONFIG_RESULT_OK);
    assert_true(f->loop.app.settings.upper_arm_m == 0.30f);
}

static void test_storage_failure_is_reported(void **state)
{
    fixture_t *f = *state;
    app_loop_boot(&f->loop);
    fake_storage.fail_erase_in = 1u;
    can_config_response_t r = request(f, CAN_CONFIG_OP_SAVE_TO_FLASH, 0u, 0.0f);
    assert_int_equal(r.result, CAN_CONFIG_RESULT_STORAGE_ERROR);
    assert_int_equal(f->loop.counters.storage_errors, 1);
}

static void test_corrupt_storage_boots_on_defaults(void **state)
{
    fixture_t *f = *state;
    app_loop_boot(&f->loop);
    request(f, CAN_CONFIG_OP_WRITE, CAN_CONFIG_PARAM_UPPER_ARM_LENGTH, 0.31f);
    request(f, CAN_CONFIG_OP_SAVE_TO_FLASH, 0u, 0.0f);
    fake_storage.bytes[0][3] ^= 0x10u;
    app_loop_boot(&f->loop);
    assert_int_equal(f->loop.settings_source, SETTINGS_SOURCE_DEFAULTS_INVALID);
    assert_true(f->loop.app.settings.upper_arm_m == 0.30f);
    /* The status says where the settings came from (StatusFaults bit 26). */
    millisecond(f, true);
    assert_int_equal((last_sent(0x192)->data[3] >> 2) & 1u, 0);
}

static void test_robot_silence_is_a_fault_with_the_led(void **state)
{
    fixture_t *f = *state;
    app_loop_boot(&f->loop);
    for (int i = 0; i < 1100; i++) {
        millisecond(f, true);
    }
    for (int i = 0; i < 501; i++) {
        millisecond(f, false);
    }
    assert_int_equal(f->loop.app.state, APP_STATE_FAULT);
    assert_true(fake_board.fault_led);
    /* The robot restarts with counter 0: taken at once after the timeout. */
    f->pose_counter = 15u;
    millisecond(f, true);
    assert_int_equal(f->loop.app.state, APP_STATE_INITIALISING);
    assert_false(fake_board.fault_led);
}

static void test_corrupted_frames_are_counted_in_the_status(void **state)
{
    fixture_t *f = *state;
    app_loop_boot(&f->loop);
    hal_can_frame_t bad = {.id = 0x100u, .dlc = 8u};
    can_frame_seal(&bad);
    bad.data[7] ^= 0x01u;
    fake_board_receive(&bad);
    hal_can_frame_t short_frame = {.id = 0x101u, .dlc = 7u};
    fake_board_receive(&short_frame);
    millisecond(f, true);
    assert_int_equal(can_reject_counters_frames(&f->loop.can.rejects), 2);
    const hal_can_frame_t *counters = last_sent(0x191);
    assert_int_equal(counters->data[0] | counters->data[1] << 8, 2);
}

/* ---------------------------------------------------------------------------------------
 * The board's calibration over the bus */

static calibration_t calibration_store;

static struct armpose_can_calibration_status_t calibration_status(const hal_can_frame_t *frame)
{
    struct armpose_can_calibration_status_t status;
    assert_true(can_frame_crc_ok(frame));
    assert_int_equal(armpose_can_calibration_status_unpack(&status, frame->data, 8), 0);
    return status;
}

static void test_calibration_needs_a_store(void **state)
{
    fixture_t *f = *state;
    app_loop_boot(&f->loop);
    assert_int_equal(request(f, CAN_CONFIG_OP_START_CALIBRATION, 0u, 0.0f).result,
                     CAN_CONFIG_RESULT_BAD_REQUEST);
    assert_int_equal(request(f, CAN_CONFIG_OP_ACCEPT_CALIBRATION, 0u, 0.0f).result,
                     CAN_CONFIG_RESULT_BAD_REQUEST);
    for (int i = 0; i < 300; i++) {
        millisecond(f, true);
    }
    assert_int_equal(sent_with_id(0, CALIBRATION_LINK_STATUS_ID), 0);
}

/* Start, collect while tracking, finish early, the fit with the watchdog fed, the result's
 * pages, a poor result refused, the rejection: the settings and the flash untouched. */
static void test_calibration_poor_result_changes_nothing(void **state)
{
    fixture_t *f = *state;
    app_loop_boot(&f->loop);
    app_loop_attach_calibration(&f->loop, &calibration_store);
    for (int i = 0; i < 100; i++) {
        millisecond(f, true);
    }
    const app_settings_t before = f->loop.app.settings;
    assert_int_equal(request(f, CAN_CONFIG_OP_START_CALIBRATION, 0u, 29.0f).result,
                     CAN_CONFIG_RESULT_OUT_OF_RANGE);
    can_config_response_t started = request(f, CAN_CONFIG_OP_START_CALIBRATION, 0u, 30.0f);
    assert_int_equal(started.result, CAN_CONFIG_RESULT_OK);
    assert_true(started.value == 30.0f);
    assert_int_equal(request(f, CAN_CONFIG_OP_START_CALIBRATION, 0u, 0.0f).result,
                     CAN_CONFIG_RESULT_BUSY);
    uint32_t first = fake_board.tx_count;
    for (int i = 0; i < 1000; i++) {
        millisecond(f, true);
    }
    /* Every 100 ms, collecting, the seconds growing; the posture goes on at 100 Hz. */
    assert_int_equal(sent_with_id(first, CALIBRATION_LINK_STATUS_ID), 10);
    assert_int_equal(sent_with_id(first, 0x182), 100);
    assert_int_equal(f->loop.app.state, APP_STATE_TRACKING);
    struct armpose_can_calibration_status_t s =
        calibration_status(last_sent(CALIBRATION_LINK_STATUS_ID));
    assert_int_equal(s.calibration_state, CAN_CALIBRATION_COLLECTING);
    assert_int_equal(s.target, 30);
    assert_near(armpose_can_calibration_status_collected_decode(s.collected), 0.9f, 0.11f);
    assert_int_equal(sent_with_id(0, CALIBRATION_LINK_RESULT_ID), 0);

    uint32_t kicks = fake_board.watchdog_kicks;
    uint32_t frames = f->loop.app.counters.frames;
    can_config_response_t finished = request(f, CAN_CONFIG_OP_FINISH_CALIBRATION, 0u, 0.0f);
    assert_int_equal(finished.result, CAN_CONFIG_RESULT_OK);
    assert_near(finished.value, 1.0f, 0.06f);
    /* The Solving status first (at most one status per 100 ms), then the fit, the
     * watchdog kicked after it (and by the tick before each pass: test_app_calibration.c;
     * a fit of too short a collection makes none). */
    for (int i = 0; i < 100 && f->loop.calibration.state != APP_CALIBRATION_RESULT; i++) {
        millisecond(f, true);
    }
    assert_true(fake_board.watchdog_kicks - kicks >= f->loop.app.counters.frames - frames + 1u);
    assert_int_equal(f->loop.calibration.state, APP_CALIBRATION_RESULT);
    assert_int_equal(f->loop.counters.calibration_solves, 1);
    bool told_solving = false;
    for (uint32_t i = first; i < fake_board.tx_count; i++) {
        if (fake_board.tx[i].id == CALIBRATION_LINK_STATUS_ID) {
            told_solving |=
                calibration_status(&fake_board.tx[i]).calibration_state == CAN_CALIBRATION_SOLVING;
        }
    }
    assert_true(told_solving);

    /* The result: every page in turn, 100 ms apart, the status saying poor and why. */
    first = fake_board.tx_count;
    for (int i = 0; i < 2100; i++) {
        millisecond(f, true);
    }
    assert_int_equal(sent_with_id(first, CALIBRATION_LINK_RESULT_ID), CALIBRATION_LINK_PAGES);
    bool seen[CALIBRATION_LINK_PAGES] = {false};
    for (uint32_t i = first; i < fake_board.tx_count; i++) {
        if (fake_board.tx[i].id == CALIBRATION_LINK_RESULT_ID) {
            assert_true(can_frame_crc_ok(&fake_board.tx[i]));
            seen[fake_board.tx[i].data[0]] = true;
        }
    }
    for (uint32_t page = 0; page < CALIBRATION_LINK_PAGES; page++) {
        assert_true(seen[page]);
    }
    s = calibration_status(last_sent(CALIBRATION_LINK_STATUS_ID));
    assert_int_equal(s.calibration_state, CAN_CALIBRATION_RESULT);
    assert_int_equal(s.verdict, CAN_CALIBRATION_VERDICT_POOR);
    assert_true(s.reasons & CALIBRATION_TOO_SHORT);

    uint32_t writes = fake_storage.writes;
    assert_int_equal(request(f, CAN_CONFIG_OP_ACCEPT_CALIBRATION, 0u, 0.0f).result,
                     CAN_CONFIG_RESULT_OUT_OF_RANGE);
    assert_memory_equal(&f->loop.app.settings, &before, sizeof before);
    assert_int_equal(fake_storage.writes, writes);
    assert_int_equal(request(f, CAN_CONFIG_OP_REJECT_CALIBRATION, 0u, 0.0f).result,
                     CAN_CONFIG_RESULT_OK);
    first = fake_board.tx_count;
    for (int i = 0; i < 500; i++) {
        millisecond(f, true);
    }
    /* One status saying Idle, then silence. */
    assert_int_equal(sent_with_id(first, CALIBRATION_LINK_STATUS_ID), 1);
    s = calibration_status(last_sent(CALIBRATION_LINK_STATUS_ID));
    assert_int_equal(s.calibration_state, CAN_CALIBRATION_IDLE);
    assert_int_equal(sent_with_id(first, CALIBRATION_LINK_RESULT_ID), 0);
    assert_memory_equal(&f->loop.app.settings, &before, sizeof before);
    assert_int_equal(fake_storage.writes, writes);
    assert_int_equal(f->loop.counters.calibration_accepts, 0);
}

/* A good result, accepted while the patient is tracked: into the running settings and the
 * flash at once, and the board boots with it. */
static void test_calibration_accepted_is_stored(void **state)
{
    fixture_t *f = *state;
    app_loop_boot(&f->loop);
    app_loop_attach_calibration(&f->loop, &calibration_store);
    for (int i = 0; i < 1100; i++) {
        millisecond(f, true);
    }
    assert_int_equal(f->loop.app.state, APP_STATE_TRACKING);
    /* The fit's outcome put in place (a real one needs a minute of reaching). */
    app_calibration_t *c = &f->loop.calibration;
    c->state = APP_CALIBRATION_RESULT;
    memset(&c->result, 0, sizeof c->result);
    c->result.value = (calibration_parameters_t){.upper_arm_m = 0.31f,
                                                 .forearm_m = 0.28f,
                                                 .shoulder_m = {0.02f, -0.06f, 0.04f},
                                                 .mount = {1.0f, 0.0f, 0.0f, 0.0f},
                                                 .accel_a_m = {-0.03f, -0.007f, -0.13f},
                                                 .accel_b_m = {-0.05f, -0.012f, -0.25f}};
    uint32_t restarts = f->loop.app.counters.restarts;
    assert_int_equal(request(f, CAN_CONFIG_OP_ACCEPT_CALIBRATION, 0u, 0.0f).result,
                     CAN_CONFIG_RESULT_OK);
    assert_int_equal(c->state, APP_CALIBRATION_IDLE);
    assert_true(f->loop.app.settings.upper_arm_m == 0.31f);
    assert_true(f->loop.app.settings.shoulder_m.y == -0.06f);
    assert_true(f->loop.app.settings.accel_b_m.x == -0.05f);
    assert_int_equal(f->loop.settings_source, SETTINGS_SOURCE_FLASH);
    assert_int_equal(f->loop.counters.config_saves, 1);
    assert_int_equal(f->loop.counters.calibration_accepts, 1);
    assert_int_equal(f->loop.app.counters.restarts, restarts + 1u); /* new geometry */
    assert_int_equal(request(f, CAN_CONFIG_OP_ACCEPT_CALIBRATION, 0u, 0.0f).result,
                     CAN_CONFIG_RESULT_BAD_REQUEST);
    /* Read back over the bus, and after a restart. */
    assert_true(request(f, CAN_CONFIG_OP_READ, CAN_CONFIG_PARAM_SHOULDER_Z, 0.0f).value == 0.04f);
    assert_true(request(f, CAN_CONFIG_OP_READ, CAN_CONFIG_PARAM_ACCEL_A_DISTANCE, 0.0f).value ==
                0.13f);
    settings_store_t store;
    app_settings_t stored;
    assert_int_equal(settings_store_load(&store, &stored), SETTINGS_SOURCE_FLASH);
    assert_memory_equal(&stored, &f->loop.app.settings, sizeof stored);
    app_loop_boot(&f->loop);
    assert_int_equal(f->loop.settings_source, SETTINGS_SOURCE_FLASH);
    assert_true(f->loop.app.settings.forearm_m == 0.28f);
}

/* The geometry parameters over the bus: negative positions, the mount's vector part. */
static void test_geometry_parameters_over_the_bus(void **state)
{
    fixture_t *f = *state;
    app_loop_boot(&f->loop);
    can_config_response_t r = request(f, CAN_CONFIG_OP_WRITE, CAN_CONFIG_PARAM_SHOULDER_Y, -0.4f);
    assert_int_equal(r.result, CAN_CONFIG_RESULT_OK);
    assert_true(r.value == -0.4f);
    r = request(f, CAN_CONFIG_OP_WRITE, CAN_CONFIG_PARAM_MOUNT_Q3, 0.6f);
    assert_int_equal(r.result, CAN_CONFIG_RESULT_OK);
    assert_near(f->loop.app.settings.mount.w, 0.8f, 1e-6f);
    r = request(f, CAN_CONFIG_OP_WRITE, CAN_CONFIG_PARAM_MOUNT_Q1, 0.9f); /* |v| > 1 */
    assert_int_equal(r.result, CAN_CONFIG_RESULT_OUT_OF_RANGE);
    assert_true(r.value == 0.0f);
    r = request(f, CAN_CONFIG_OP_WRITE, CAN_CONFIG_PARAM_ACCEL_A_DISTANCE, -0.1f);
    assert_int_equal(r.result, CAN_CONFIG_RESULT_OUT_OF_RANGE);
    r = request(f, CAN_CONFIG_OP_READ, CAN_CONFIG_PARAM_ACCEL_B_Z, 0.0f);
    assert_true(r.value == -0.22f);
}

/* A collection long enough to be fitted: the fit runs inside one pass, and its tick kicks
 * the watchdog before every pass over the windows (the board's 1 s would not cover it). */
static void test_calibration_fit_keeps_the_watchdog_fed(void **state)
{
    fixture_t *f = *state;
    app_loop_boot(&f->loop);
    app_loop_attach_calibration(&f->loop, &calibration_store);
    assert_int_equal(request(f, CAN_CONFIG_OP_START_CALIBRATION, 0u, 30.0f).result,
                     CAN_CONFIG_RESULT_OK);
    uint32_t most_kicks = 0;
    for (int i = 0; i < 31000 && f->loop.calibration.state != APP_CALIBRATION_RESULT; i++) {
        uint32_t kicks = fake_board.watchdog_kicks;
        millisecond(f, true);
        if (fake_board.watchdog_kicks - kicks > most_kicks) {
            most_kicks = fake_board.watchdog_kicks - kicks;
        }
        fake_board.tx_count = 0; /* the fake's log holds 4096 frames */
    }
    assert_int_equal(f->loop.calibration.state, APP_CALIBRATION_RESULT);
    assert_true(f->loop.calibration.result.iterations > 0u);
    /* One kick per frame, one after the fit, and the tick's: one per pass. */
    assert_true(most_kicks > 10u);
    assert_int_equal(f->loop.app.state, APP_STATE_TRACKING);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup_teardown(test_boot_brings_the_board_up, setup, teardown),
        cmocka_unit_test_setup_teardown(test_clock_failure_still_runs_with_the_led_on, setup,
                                        teardown),
        cmocka_unit_test_setup_teardown(test_tracks_and_publishes, setup, teardown),
        cmocka_unit_test_setup_teardown(test_full_mailboxes_never_block_and_drops_are_counted,
                                        setup, teardown),
        cmocka_unit_test_setup_teardown(test_configuration_requests, setup, teardown),
        cmocka_unit_test_setup_teardown(test_saves_are_rate_limited, setup, teardown),
        cmocka_unit_test_setup_teardown(test_storage_failure_is_reported, setup, teardown),
        cmocka_unit_test_setup_teardown(test_corrupt_storage_boots_on_defaults, setup, teardown),
        cmocka_unit_test_setup_teardown(test_robot_silence_is_a_fault_with_the_led, setup,
                                        teardown),
        cmocka_unit_test_setup_teardown(test_corrupted_frames_are_counted_in_the_status, setup,
                                        teardown),
        cmocka_unit_test_setup_teardown(test_calibration_needs_a_store, setup, teardown),
        cmocka_unit_test_setup_teardown(test_calibration_poor_result_changes_nothing, setup,
                                        teardown),
        cmocka_unit_test_setup_teardown(test_calibration_accepted_is_stored, setup, teardown),
        cmocka_unit_test_setup_teardown(test_geometry_parameters_over_the_bus, setup, teardown),
        cmocka_unit_test_setup_teardown(test_calibration_fit_keeps_the_watchdog_fed, setup,
                                        teardown),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
