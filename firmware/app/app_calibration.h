/* The board's own calibration (calibration.h): a minute of the patient's ordinary movement,
 * collected while the board keeps tracking, then fitted, then offered to the tool, which
 * accepts it (the fitted geometry goes into the settings) or rejects it (nothing changes).
 *
 * States (the CAN CalibrationState values, calibration_link.h):
 *   IDLE        nothing collected or offered
 *   COLLECTING  every sample the estimator gets goes to the store too, until target_s
 *               seconds are collected, the store is full, or the tool finishes early
 *   SOLVING     the fit is due or running (calibration_solve_ticking: seconds on the
 *               board, blocking; the caller's tick keeps the watchdog fed)
 *   RESULT      a result, good or poor, waits for accept or reject; a poor one cannot be
 *               accepted
 * The store is the caller's (sizeof(calibration_t), tens of kilobytes): a platform without
 * room for one passes NULL and every request is refused as unavailable.
 *
 * No HAL calls; app_loop.c wires it to the configuration requests and the bus. */
#ifndef ARMPOSE_APP_CALIBRATION_H
#define ARMPOSE_APP_CALIBRATION_H

#include <stdbool.h>
#include <stdint.h>

#include "app_settings.h"
#include "armpose/calibration.h"
#include "armpose/estimator.h"

/* A minute, the fit's design length; within [CALIBRATION_MIN_DURATION_S, the capacity]. */
#define APP_CALIBRATION_DEFAULT_S 60.0f
#define APP_CALIBRATION_CAPACITY_S ((float)CALIBRATION_CAPACITY * CALIBRATION_WINDOW_S)

typedef enum {
    APP_CALIBRATION_IDLE = 0,
    APP_CALIBRATION_COLLECTING = 1,
    APP_CALIBRATION_SOLVING = 2,
    APP_CALIBRATION_RESULT = 3
} app_calibration_state_t;

typedef enum {
    APP_CALIBRATION_OK = 0,
    APP_CALIBRATION_UNAVAILABLE,  /* no store on this platform */
    APP_CALIBRATION_BUSY,         /* collecting or solving already */
    APP_CALIBRATION_WRONG_STATE,  /* nothing to finish or accept */
    APP_CALIBRATION_BAD_DURATION, /* outside [minimum, capacity] seconds */
    APP_CALIBRATION_POOR          /* the result is not good, or the settings refuse it */
} app_calibration_error_t;

typedef struct {
    calibration_t *store;
    app_calibration_state_t state;
    float target_s;
    calibration_result_t result; /* in RESULT */
} app_calibration_t;

void app_calibration_init(app_calibration_t *calibration, calibration_t *store);
/* From IDLE or RESULT (the result offered is dropped): collects for seconds (0: the
 * default) against the estimator configuration the settings give now. */
app_calibration_error_t app_calibration_start(app_calibration_t *calibration,
                                              const app_settings_t *settings, float seconds);
/* One sample as the estimator got it; moves to SOLVING when the collection is complete. */
void app_calibration_add(app_calibration_t *calibration, const estimator_sample_t *sample);
/* COLLECTING -> SOLVING with what was collected. */
app_calibration_error_t app_calibration_finish(app_calibration_t *calibration);
/* In SOLVING: the fit (tick as calibration_solve_ticking), then RESULT. */
void app_calibration_solve(app_calibration_t *calibration, calibration_tick_t tick, void *context);
/* In RESULT with a good result: *settings with the fitted geometry laid over it, if the
 * settings stay valid; the state stays RESULT until app_calibration_reject (the caller
 * stores first). Otherwise *settings is untouched. */
app_calibration_error_t app_calibration_accept(const app_calibration_t *calibration,
                                               app_settings_t *settings);
/* Back to IDLE from any state but SOLVING; nothing else changes. */
app_calibration_error_t app_calibration_reject(app_calibration_t *calibration);

float app_calibration_collected_s(const app_calibration_t *calibration);
bool app_calibration_result_good(const app_calibration_t *calibration);

#endif
