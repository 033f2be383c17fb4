/* What the board publishes, from the application's state: the inputs of can_publish's
 * posture and status encoders. One place, so that the board loop and the emulated bench
 * encode the same messages. */
#ifndef ARMPOSE_APP_MESSAGES_H
#define ARMPOSE_APP_MESSAGES_H

#include <stdbool.h>

#include "app.h"
#include "app_calibration.h"
#include "calibration_link.h"
#include "can_frame_guard.h"
#include "can_publish.h"
#include "hal_can.h"

can_posture_t app_posture_message(const app_step_result_t *result);
/* rejects: the CAN receiver's counters; bus: the controller's status, NULL for all clear. */
can_status_t app_status_message(const app_t *app, const app_step_result_t *result,
                                const can_reject_counters_t *rejects, bool config_from_flash,
                                const hal_can_status_t *bus);

/* The calibration's progress, and its result in the order of CalibrationResult's pages. */
can_calibration_status_t app_calibration_status_message(const app_calibration_t *calibration);
can_calibration_values_t app_calibration_values_message(const calibration_result_t *result);

#endif
