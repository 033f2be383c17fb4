#include "app_calibration.h"

#include <stddef.h>

void app_calibration_init(app_calibration_t *calibration, calibration_t *store)
{
    *calibration = (app_calibration_t){.store = store, .state = APP_CALIBRATION_IDLE};
}

app_calibration_error_t app_calibration_start(app_calibration_t *calibration,
                                              const app_settings_t *settings, float seconds)
{
    if (calibration->store == NULL) {
        return APP_CALIBRATION_UNAVAILABLE;
    }
    if (calibration->state == APP_CALIBRATION_COLLECTING ||
        calibration->state == APP_CALIBRATION_SOLVING) {
        return APP_CALIBRATION_BUSY;
    }
    float target = seconds == 0.0f ? APP_CALIBRATION_DEFAULT_S : seconds;
    /* False for NaN too. */
    if (!(target >= CALIBRATION_MIN_DURATION_S && target <= APP_CALIBRATION_CAPACITY_S)) {
        return APP_CALIBRATION_BAD_DURATION;
    }
    estimator_config_t nominal;
    app_settings_apply(settings, &nominal, NULL);
    if (calibration_initialise(calibration->store, &nominal) != ESTIMATOR_OK) {
        /* Settings that validate give a configuration the estimator takes. */
        return APP_CALIBRATION_POOR;
    }
    calibration->target_s = target;
    calibration->state = APP_CALIBRATION_COLLECTING;
    return APP_CALIBRATION_OK;
}

void app_calibration_add(app_calibration_t *calibration, const estimator_sample_t *sample)
{
    if (calibration->state != APP_CALIBRATION_COLLECTING) {
        return;
    }
    (void)calibration_add(calibration->store, sample);
    /* A full store keeps refusing samples: nothing more to wait for. */
    if (calibration_collected_s(calibration->store) >= calibration->target_s ||
        calibration->store->window_count >= CALIBRATION_CAPACITY) {
        calibration->state = APP_CALIBRATION_SOLVING;
    }
}

app_calibration_error_t app_calibration_finish(app_calibration_t *calibration)
{
    if (calibration->state == APP_CALIBRATION_SOLVING) {
        return APP_CALIBRATION_BUSY;
    }
    if (calibration->state != APP_CALIBRATION_COLLECTING) {
        return calibration->store == NULL ? APP_CALIBRATION_UNAVAILABLE
                                          : APP_CALIBRATION_WRONG_STATE;
    }
    calibration->state = APP_CALIBRATION_SOLVING;
    return APP_CALIBRATION_OK;
}

void app_calibration_solve(app_calibration_t *calibration, calibration_tick_t tick, void *context)
{
    if (calibration->state != APP_CALIBRATION_SOLVING) {
        return;
    }
    calibration_solve_ticking(calibration->store, &calibration->result, tick, context);
    calibration->state = APP_CALIBRATION_RESULT;
}

app_calibration_error_t app_calibration_accept(const app_calibration_t *calibration,
                                               app_settings_t *settings)
{
    if (calibration->state != APP_CALIBRATION_RESULT) {
        return calibration->store == NULL ? APP_CALIBRATION_UNAVAILABLE
                                          : APP_CALIBRATION_WRONG_STATE;
    }
    if (!calibration_good(&calibration->result)) {
        return APP_CALIBRATION_POOR;
    }
    /* Only what the fit found changes: the rest of the configuration is the settings'. */
    estimator_config_t config;
    app_settings_apply(settings, &config, NULL);
    calibration_apply(&calibration->result.value, &config);
    app_settings_t candidate = *settings;
    app_settings_take_geometry(&candidate, &config);
    if (app_settings_validate(&candidate) != APP_SETTINGS_OK) {
        return APP_CALIBRATION_POOR;
    }
    *settings = candidate;
    return APP_CALIBRATION_OK;
}

app_calibration_error_t app_calibration_reject(app_calibration_t *calibration)
{
    if (calibration->store == NULL) {
        return APP_CALIBRATION_UNAVAILABLE;
    }
    if (calibration->state == APP_CALIBRATION_SOLVING) {
        return APP_CALIBRATION_BUSY;
    }
    calibration->state = APP_CALIBRATION_IDLE;
    return APP_CALIBRATION_OK;
}

float app_calibration_collected_s(const app_calibration_t *calibration)
{
    if (calibration->store == NULL || calibration->state == APP_CALIBRATION_IDLE) {
        return 0.0f;
    }
    return calibration_collected_s(calibration->store);
}

bool app_calibration_result_good(const app_calibration_t *calibration)
{
    return calibration->state == APP_CALIBRATION_RESULT && calibration_good(&calibration->result);
}
