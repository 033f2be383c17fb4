/* The board's main loop over the HAL: boot (settings from storage, CAN, watchdog, sampling),
 * then forever: receive CAN (hand poses, configuration requests), take the ADC frame, run
 * the application step, queue posture and status frames, feed the transmit mailboxes.
 *
 * Nothing here waits on the bus. Frames go through a software queue into the controller's
 * mailboxes as they free up (the five posture frames of a sample outnumber bxCAN's three
 * mailboxes); a group of frames that does not fit flushes the queue (the newest data wins)
 * and every frame not sent is counted. The watchdog is kicked once per processed frame, so
 * a stalled sampling chain resets the board (unless sampling never started: then a reset
 * would only repeat the failure); its timeout covers a flash sector erase (SaveToFlash, up
 * to 500 ms at 32-bit parallelism). A calibration's fit keeps kicking it through its tick.
 *
 * Calibration requests (ConfigRequest operations 5..8): StartCalibration (Value: seconds, 0
 * for the default), FinishCalibration, AcceptCalibration (the fitted geometry into the
 * settings and saved to flash at once: the patient is not being treated during a
 * calibration, so unlike SaveToFlash it does not wait for the robot to stop; at most once a
 * second as every save), RejectCalibration. CalibrationStatus goes out every 100 ms while a
 * calibration is active, CalibrationResult's pages in turn every 100 ms while a result
 * waits. */
#ifndef ARMPOSE_APP_LOOP_H
#define ARMPOSE_APP_LOOP_H

#include <stdbool.h>
#include <stdint.h>

#include "app.h"
#include "app_calibration.h"
#include "can_receiver.h"
#include "hal_can.h"
#include "hal_status.h"
#include "settings_store.h"

#define APP_LOOP_WATCHDOG_MS 1000u
#define APP_LOOP_CAN_BITRATE 1000000u
#define APP_LOOP_OVERSAMPLE 4u
/* Frames received per poll at most: a flood of frames cannot starve the sample path (two
 * hand pose halves arrive per millisecond; the controller's ring holds more). */
#define APP_LOOP_RX_PER_POLL 16u
#define APP_LOOP_TX_QUEUE 16u /* a posture sample, a status cycle and a response fit */
#define APP_LOOP_SAVE_INTERVAL_US 1000000u

typedef enum {
    APP_LOOP_BOOT_OK = 0,
    APP_LOOP_BOOT_CLOCK,    /* the clock tree failed: running on the internal clock */
    APP_LOOP_BOOT_SETTINGS, /* settings refused even as defaults (a build error) */
    APP_LOOP_BOOT_CAN,
    APP_LOOP_BOOT_WATCHDOG,
    APP_LOOP_BOOT_SAMPLING
} app_loop_boot_t;

typedef struct {
    uint32_t tx_dropped;        /* frames not sent: flushed from a full queue, refused by
                                     * the controller, or no controller */
    uint32_t tx_clamped_values; /* values sent as their signal's limit (can_publish) */
    uint32_t config_requests;
    uint32_t config_saves;
    uint32_t storage_errors;
    uint32_t calibration_solves;
    uint32_t calibration_accepts;
} app_loop_counters_t;

typedef struct {
    app_t app;
    can_receiver_t can;
    settings_store_t store;
    settings_source_t settings_source;
    bool after_watchdog_reset;
    app_loop_boot_t boot;
    app_step_result_t last; /* the last step's result */
    bool saved_once;
    uint64_t last_save_us;
    bool pose_lost_seen;
    uint8_t posture_counter;
    uint8_t status_counter;
    hal_can_frame_t tx_queue[APP_LOOP_TX_QUEUE];
    uint32_t tx_head;
    uint32_t tx_count;
    app_loop_counters_t counters;
    /* The board's calibration (app_calibration.h) and its two messages, each at most once
     * per CALIBRATION_LINK_INTERVAL_MS. */
    app_calibration_t calibration;
    bool calibration_status_sent;
    uint64_t calibration_status_us;
    bool calibration_page_sent;
    uint64_t calibration_page_us;
    uint32_t calibration_page;
    bool calibration_idle_report;  /* one status saying Idle after a calibration ends */
    bool calibration_solving_told; /* the Solving status is queued: the fit may start */
    uint8_t calibration_status_counter;
    uint8_t calibration_result_counter;
} app_loop_t;

/* Brings the board up. Every failure is reported and the loop still runs as far as it can:
 * without CAN it samples and estimates (the fault LED says so), without sampling it answers
 * configuration requests. The fault LED is on after any failure. */
app_loop_boot_t app_loop_boot(app_loop_t *loop);
/* Gives the loop a calibration store (after app_loop_boot, before the first poll); without
 * one, the calibration requests are answered BadRequest. */
void app_loop_attach_calibration(app_loop_t *loop, calibration_t *store);
/* One pass; true when an ADC frame was processed. Never waits, except for a calibration's
 * fit, which runs in the pass after its Solving status was queued and takes seconds on the
 * board: the watchdog is kicked and the transmit queue fed throughout, nothing is received
 * and no frame is sampled meanwhile (the frames lost show as a gap: the estimator restarts). */
bool app_loop_poll(app_loop_t *loop);
/* poll, and idle when nothing is left to do. Does not return. */
void app_loop_run(app_loop_t *loop);

#endif
