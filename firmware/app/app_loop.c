#include "app_loop.h"

#include <stddef.h>

#include "app_messages.h"
#include "calibration_link.h"
#include "can_publish.h"
#include "config_link.h"
#include "hal_board.h"
#include "hal_sampling.h"
#include "hal_time.h"
#include "hal_watchdog.h"
#include "saturating.h"


app_loop_boot_t app_loop_boot(app_loop_t *loop)
{
    *loop = (app_loop_t){.boot = APP_LOOP_BOOT_OK};
    if (hal_board_init() != HAL_OK) {
        loop->boot = APP_LOOP_BOOT_CLOCK;
    }
    loop->after_watchdog_reset = hal_watchdog_caused_reset();
    app_settings_t settings;
    loop->settings_source = settings_store_load(&loop->store, &settings);
    if (app_init(&loop->app, &settings) != APP_OK) {
        loop->boot = APP_LOOP_BOOT_SETTINGS;
        hal_fault_led_set(true);
        return loop->boot;
    }
    can_receiver_init(&loop->can);
    hal_can_filter_t filters[CAN_RECEIVER_FILTERS];
    can_receiver_filters(filters);
    if (hal_can_start(APP_LOOP_CAN_BITRATE, filters, CAN_RECEIVER_FILTERS) != HAL_OK &&
        loop->boot == APP_LOOP_BOOT_OK) {
        loop->boot = APP_LOOP_BOOT_CAN;
    }
    if (hal_watchdog_start(APP_LOOP_WATCHDOG_MS) != HAL_OK && loop->boot == APP_LOOP_BOOT_OK) {
        loop->boot = APP_LOOP_BOOT_WATCHDOG;
    }
    if (hal_sampling_start(APP_FRAME_RATE_HZ, APP_LOOP_OVERSAMPLE) != HAL_OK &&
        loop->boot == APP_LOOP_BOOT_OK) {
        loop->boot = APP_LOOP_BOOT_SAMPLING;
    }
    hal_fault_led_set(loop->boot != APP_LOOP_BOOT_OK);
    app_start(&loop->app);
    return loop->boot;
}

void app_loop_attach_calibration(app_loop_t *loop, calibration_t *store)
{
    app_calibration_init(&loop->calibration, store);
}

/* ---------------------------------------------------------------------------------------
 * Transmit queue */

/* A group (a posture sample, a status cycle, a response) goes in whole or not at all, so
 * that no sample is torn. When it does not fit, the queue is flushed first: after an outage
 * the newest data matters, not what was waiting since it began. Every frame not sent is
 * counted. Without a started controller nothing is queued. */
static void queue_frames(app_loop_t *loop, const hal_can_frame_t *frames, uint32_t count)
{
    if (loop->boot == APP_LOOP_BOOT_CAN) {
        saturating_add(&loop->counters.tx_dropped, count);
        return;
    }
    if (APP_LOOP_TX_QUEUE - loop->tx_count < count) {
        saturating_add(&loop->counters.tx_dropped, loop->tx_count);
        loop->tx_head = 0u;
        loop->tx_count = 0u;
    }
    for (uint32_t i = 0; i < count; i++) {
        loop->tx_queue[(loop->tx_head + loop->tx_count) % APP_LOOP_TX_QUEUE] = frames[i];
        loop->tx_count++;
    }
}

/* BUSY (mailboxes full) is retried on the next pass; any other refusal drops that frame. */
static void feed_mailboxes(app_loop_t *loop)
{
    while (loop->tx_count > 0u) {
        hal_status_t status = hal_can_transmit(&loop->tx_queue[loop->tx_head]);
        if (status == HAL_ERROR_BUSY) {
            return;
        }
        if (status != HAL_OK) {
            saturating_add(&loop->counters.tx_dropped, 1u);
        }
        loop->tx_head = (loop->tx_head + 1u) % APP_LOOP_TX_QUEUE;
        loop->tx_count--;
    }
}

/* ---------------------------------------------------------------------------------------
 * Configuration requests */

static uint8_t config_result_of(app_settings_error_t error)
{
    switch (error) {
        case APP_SETTINGS_OK:
            return CAN_CONFIG_RESULT_OK;
        case APP_SETTINGS_ERROR_UNKNOWN_PARAMETER:
            return CAN_CONFIG_RESULT_UNKNOWN_PARAMETER;
        default:
            return CAN_CONFIG_RESULT_OUT_OF_RANGE;
    }
}

/* At most one save per APP_LOOP_SAVE_INTERVAL_US, so that a flood of requests cannot wear
 * the flash. */
static bool rested(const app_loop_t *loop)
{
    return !loop->saved_once || hal_time_us() - loop->last_save_us >= APP_LOOP_SAVE_INTERVAL_US;
}

/* Saving erases a flash sector, which stalls the core for up to 500 ms: only while no
 * patient is tracked (before the first robot pose, or after it was lost). */
static bool may_save(const app_loop_t *loop)
{
    bool idle =
        loop->app.state == APP_STATE_WAITING_POSE || (loop->app.faults & APP_FAULT_POSE_LOST) != 0u;
    return idle && rested(loop);
}

static uint8_t save_settings(app_loop_t *loop)
{
    uint8_t result = CAN_CONFIG_RESULT_OK;
    hal_watchdog_kick();
    loop->saved_once = true;
    loop->last_save_us = hal_time_us();
    if (settings_store_save(&loop->store, &loop->app.settings) == SETTINGS_SAVE_OK) {
        saturating_add(&loop->counters.config_saves, 1u);
        loop->settings_source = SETTINGS_SOURCE_FLASH;
    } else {
        saturating_add(&loop->counters.storage_errors, 1u);
        result = CAN_CONFIG_RESULT_STORAGE_ERROR;
    }
    hal_watchdog_kick();
    return result;
}

static uint8_t calibration_result_of(app_calibration_error_t error)
{
    switch (error) {
        case APP_CALIBRATION_OK:
            return CAN_CONFIG_RESULT_OK;
        case APP_CALIBRATION_BUSY:
            return CAN_CONFIG_RESULT_BUSY;
        case APP_CALIBRATION_BAD_DURATION:
        case APP_CALIBRATION_POOR:
            return CAN_CONFIG_RESULT_OUT_OF_RANGE;
        case APP_CALIBRATION_UNAVAILABLE:
        case APP_CALIBRATION_WRONG_STATE:
            break;
    }
    return CAN_CONFIG_RESULT_BAD_REQUEST;
}

static void calibration_ended(app_loop_t *loop)
{
    loop->calibration_idle_report = true;
    loop->calibration_solving_told = false;
}

/* The result into the settings, then into flash. A refusal changes nothing; a storage error
 * leaves the new settings running and the result on offer, so that accepting again retries
 * the save. */
static uint8_t accept_calibration(app_loop_t *loop)
{
    app_settings_t candidate = loop->app.settings;
    app_calibration_error_t error = app_calibration_accept(&loop->calibration, &candidate);
    if (error != APP_CALIBRATION_OK) {
        return calibration_result_of(error);
    }
    if (!rested(loop)) {
        return CAN_CONFIG_RESULT_BUSY;
    }
    if (app_reconfigure(&loop->app, &candidate) != APP_OK) {
        return CAN_CONFIG_RESULT_OUT_OF_RANGE;
    }
    uint8_t result = save_settings(loop);
    if (result == CAN_CONFIG_RESULT_OK) {
        saturating_add(&loop->counters.calibration_accepts, 1u);
        (void)app_calibration_reject(&loop->calibration);
        calibration_ended(loop);
    }
    return result;
}

static can_config_response_t serve_request(app_loop_t *loop, const can_config_request_t *req)
{
    if (req->result != CAN_CONFIG_RESULT_OK) {
        return config_link_answer(req, req->result, req->value);
    }
    app_t *app = &loop->app;
    float value = req->value;
    uint8_t result = CAN_CONFIG_RESULT_OK;
    switch (req->operation) {
        case CAN_CONFIG_OP_READ:
            result = config_result_of(app_settings_get(&app->settings, req->parameter_id, &value));
            break;
        case CAN_CONFIG_OP_WRITE: {
            app_settings_t candidate = app->settings;
            result = config_result_of(app_settings_set(&candidate, req->parameter_id, req->value));
            if (result == CAN_CONFIG_RESULT_OK && app_reconfigure(app, &candidate) != APP_OK) {
                result = CAN_CONFIG_RESULT_OUT_OF_RANGE;
            }
            (void)app_settings_get(&app->settings, req->parameter_id, &value);
            break;
        }
        case CAN_CONFIG_OP_SAVE_TO_FLASH:
            if (!may_save(loop)) {
                result = CAN_CONFIG_RESULT_BUSY;
                break;
            }
            result = save_settings(loop);
            break;
        case CAN_CONFIG_OP_RESET_FILTER:
            app_reset_filter(app);
            break;
        case CAN_CONFIG_OP_RESTORE_DEFAULTS: {
            app_settings_t defaults;
            app_settings_default(&defaults);
            if (app_reconfigure(app, &defaults) != APP_OK) {
                result = CAN_CONFIG_RESULT_BAD_REQUEST;
            } else {
                loop->settings_source = SETTINGS_SOURCE_DEFAULTS_EMPTY;
            }
            break;
        }
        case CAN_CONFIG_OP_START_CALIBRATION:
            result = calibration_result_of(
                app_calibration_start(&loop->calibration, &app->settings, req->value));
            if (result == CAN_CONFIG_RESULT_OK) {
                value = loop->calibration.target_s;
                loop->calibration_page = 0u;
                loop->calibration_idle_report = false;
                loop->calibration_solving_told = false;
            }
            break;
        case CAN_CONFIG_OP_FINISH_CALIBRATION:
            result = calibration_result_of(app_calibration_finish(&loop->calibration));
            value = app_calibration_collected_s(&loop->calibration);
            break;
        case CAN_CONFIG_OP_ACCEPT_CALIBRATION:
            result = accept_calibration(loop);
            break;
        case CAN_CONFIG_OP_REJECT_CALIBRATION:
            result = calibration_result_of(app_calibration_reject(&loop->calibration));
            if (result == CAN_CONFIG_RESULT_OK) {
                calibration_ended(loop);
            }
            break;
        default:
            result = CAN_CONFIG_RESULT_BAD_REQUEST;
            break;
    }
    return config_link_answer(req, result, value);
}

/* ---------------------------------------------------------------------------------------
 * Receive */

static void receive(app_loop_t *loop)
{
    hal_can_frame_t frame;
    for (uint32_t i = 0; i < APP_LOOP_RX_PER_POLL && hal_can_receive(&frame); i++) {
        /* Written only for CAN_RECEIVER_HAND_POSE; zeroed because a whole-program build
         * cannot prove that and warns. */
        hand_pose_t pose = {0};
        can_config_request_t request;
        switch (can_receiver_process(&loop->can, &frame, &pose, &request)) {
            case CAN_RECEIVER_HAND_POSE:
                app_set_hand_pose(&loop->app, pose.wrist_m, pose.hand, hal_time_us());
                break;
            case CAN_RECEIVER_CONFIG_REQUEST: {
                saturating_add(&loop->counters.config_requests, 1u);
                can_config_response_t response = serve_request(loop, &request);
                hal_can_frame_t out;
                config_link_encode_response(&response, &out);
                queue_frames(loop, &out, 1u);
                break;
            }
            case CAN_RECEIVER_NOTHING:
                break;
        }
    }
}

/* ---------------------------------------------------------------------------------------
 * Publish */

static void publish_posture(app_loop_t *loop, const app_step_result_t *result)
{
    can_posture_t posture = app_posture_message(result);
    hal_can_frame_t frames[CAN_PUBLISH_POSTURE_FRAMES];
    saturating_add(&loop->counters.tx_clamped_values,
                   can_publish_posture(&posture, loop->posture_counter, frames));
    loop->posture_counter = can_counter_next(loop->posture_counter);
    queue_frames(loop, frames, CAN_PUBLISH_POSTURE_FRAMES);
}

static void publish_status(app_loop_t *loop, const app_step_result_t *result)
{
    hal_can_status_t bus;
    hal_can_get_status(&bus);
    can_status_t status = app_status_message(&loop->app, result, &loop->can.rejects,
                                             loop->settings_source == SETTINGS_SOURCE_FLASH, &bus);
    hal_can_frame_t frames[CAN_PUBLISH_STATUS_FRAMES];
    saturating_add(&loop->counters.tx_clamped_values,
                   can_publish_status(&status, loop->status_counter, frames));
    loop->status_counter = can_counter_next(loop->status_counter);
    queue_frames(loop, frames, CAN_PUBLISH_STATUS_FRAMES);
}

/* Each message at most once per CALIBRATION_LINK_INTERVAL_MS of the board's time. */
static bool interval_passed(bool sent, uint64_t last_us)
{
    return !sent || hal_time_us() - last_us >= (uint64_t)CALIBRATION_LINK_INTERVAL_MS * 1000u;
}

static void publish_calibration(app_loop_t *loop)
{
    const app_calibration_t *calibration = &loop->calibration;
    bool active = calibration->state != APP_CALIBRATION_IDLE;
    if ((active || loop->calibration_idle_report) &&
        interval_passed(loop->calibration_status_sent, loop->calibration_status_us)) {
        can_calibration_status_t status = app_calibration_status_message(calibration);
        hal_can_frame_t frame;
        saturating_add(
            &loop->counters.tx_clamped_values,
            calibration_link_encode_status(&status, loop->calibration_status_counter, &frame));
        loop->calibration_status_counter = can_counter_next(loop->calibration_status_counter);
        queue_frames(loop, &frame, 1u);
        loop->calibration_status_sent = true;
        loop->calibration_status_us = hal_time_us();
        loop->calibration_idle_report = false;
        if (calibration->state == APP_CALIBRATION_SOLVING) {
            loop->calibration_solving_told = true;
        }
    }
    if (calibration->state == APP_CALIBRATION_RESULT &&
        interval_passed(loop->calibration_page_sent, loop->calibration_page_us)) {
        can_calibration_values_t values = app_calibration_values_message(&calibration->result);
        hal_can_frame_t frame;
        saturating_add(&loop->counters.tx_clamped_values,
                       calibration_link_encode_page(&values, loop->calibration_page,
                                                    loop->calibration_result_counter, &frame));
        loop->calibration_result_counter = can_counter_next(loop->calibration_result_counter);
        loop->calibration_page = (loop->calibration_page + 1u) % CALIBRATION_LINK_PAGES;
        queue_frames(loop, &frame, 1u);
        loop->calibration_page_sent = true;
        loop->calibration_page_us = hal_time_us();
    }
}

/* Before every pass of the fit over its windows. */
static void solve_tick(void *context)
{
    app_loop_t *loop = context;
    hal_watchdog_kick();
    publish_calibration(loop);
    feed_mailboxes(loop);
}

static void solve_calibration(app_loop_t *loop)
{
    app_calibration_solve(&loop->calibration, solve_tick, loop);
    hal_watchdog_kick();
    saturating_add(&loop->counters.calibration_solves, 1u);
    loop->calibration_solving_told = false;
    loop->calibration_page = 0u;
    loop->calibration_page_sent = false;
}

/* ---------------------------------------------------------------------------------------
 * The loop */

bool app_loop_poll(app_loop_t *loop)
{
    receive(loop);
    hal_adc_frame_t frame;
    bool stepped = hal_sampling_take(&frame);
    if (stepped) {
        app_step(&loop->app, &frame, &loop->last);
        if (loop->last.estimated) {
            app_calibration_add(&loop->calibration, &loop->last.sample);
        }
        bool pose_lost = (loop->last.faults & APP_FAULT_POSE_LOST) != 0u;
        if (pose_lost && !loop->pose_lost_seen) {
            /* A robot that comes back may have restarted its counters. */
            can_receiver_pose_timeout(&loop->can);
        }
        loop->pose_lost_seen = pose_lost;
        if (loop->last.publish_posture) {
            publish_posture(loop, &loop->last);
        }
        if (loop->last.publish_status) {
            publish_status(loop, &loop->last);
        }
        hal_fault_led_set(loop->last.state == APP_STATE_FAULT || loop->boot != APP_LOOP_BOOT_OK);
        hal_watchdog_kick();
    } else if (loop->boot == APP_LOOP_BOOT_SAMPLING) {
        /* No frames will come: resetting would only repeat the failed start, forever. */
        hal_watchdog_kick();
    }
    publish_calibration(loop);
    feed_mailboxes(loop);
    if (loop->calibration.state == APP_CALIBRATION_SOLVING && loop->calibration_solving_told) {
        solve_calibration(loop);
    }
    return stepped;
}

void app_loop_run(app_loop_t *loop)
{
    for (;;) {
        /* Idle only with nothing queued: mailboxes free up without an interrupt we wait on. */
        if (!app_loop_poll(loop) && loop->tx_count == 0u) {
            hal_board_idle();
        }
    }
}
