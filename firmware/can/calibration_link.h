/* The board's calibration on CAN (firmware/can/armpose.dbc): its progress in
 * CalibrationStatus (0x1A0) and its result in the pages of CalibrationResult (0x1A1),
 * from plain structs, sealed with counter and CRC, so that the application needs neither
 * cantools types nor signal scalings.
 *
 * A value beyond its signal's range goes out as the limit, a non-finite one as 0; the
 * encoders return how many values had to be changed so (as can_publish.h). */
#ifndef ARMPOSE_CALIBRATION_LINK_H
#define ARMPOSE_CALIBRATION_LINK_H

#include <stdint.h>

#include "hal_can.h"

#define CALIBRATION_LINK_STATUS_ID 0x1A0u
#define CALIBRATION_LINK_RESULT_ID 0x1A1u
/* The DBC's GenMsgDelayTime of both messages: the least time between two frames of one. */
#define CALIBRATION_LINK_INTERVAL_MS 100u
/* upper arm, forearm, shoulder x y z, mount q0 q1 q2 q3, accel A x y z, accel B x y z, gyro
 * bias x y z, time offset: the order of the DBC's signals (and of the Sd* signals). */
#define CALIBRATION_LINK_VALUES 19u
#define CALIBRATION_LINK_VALUE_PAGES 19u /* values then deviations, two a page */
#define CALIBRATION_LINK_COUNTS_PAGE 19u
#define CALIBRATION_LINK_RESIDUAL_PAGE 20u
#define CALIBRATION_LINK_PAGES 21u

/* The DBC's VAL_ tables. */
typedef enum {
    CAN_CALIBRATION_IDLE = 0,
    CAN_CALIBRATION_COLLECTING = 1,
    CAN_CALIBRATION_SOLVING = 2,
    CAN_CALIBRATION_RESULT = 3
} can_calibration_state_t;

typedef enum {
    CAN_CALIBRATION_VERDICT_NONE = 0,
    CAN_CALIBRATION_VERDICT_GOOD = 1,
    CAN_CALIBRATION_VERDICT_POOR = 2
} can_calibration_verdict_t;

typedef struct {
    uint8_t state;    /* can_calibration_state_t */
    uint8_t verdict;  /* can_calibration_verdict_t */
    uint32_t reasons; /* bits 0..15 are sent */
    float collected_s;
    uint32_t target_s;
} can_calibration_status_t;

typedef struct {
    float value[CALIBRATION_LINK_VALUES];
    float deviation[CALIBRATION_LINK_VALUES];
    uint32_t samples_used;
    uint32_t windows_used;
    uint32_t iterations;
    float residual_rad;
} can_calibration_values_t;

uint32_t calibration_link_encode_status(const can_calibration_status_t *status, uint8_t counter,
                                        hal_can_frame_t *frame);
/* Page 0..CALIBRATION_LINK_PAGES - 1 of the result (a larger page is sent as page 0). */
uint32_t calibration_link_encode_page(const can_calibration_values_t *values, uint32_t page,
                                      uint8_t counter, hal_can_frame_t *frame);

#endif
