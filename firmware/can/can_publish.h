/* What the board sends: the five posture frames of a sample (0x180..0x184) and the three
 * status frames of a cycle (0x190..0x192), built from plain structs and sealed with counter
 * and CRC, so that the application needs neither cantools types nor signal scalings
 * (firmware/can/armpose.dbc).
 *
 * Every value is sent: a value beyond its signal's range goes out as the range's limit, a
 * non-finite one as 0 (a quaternion as the identity), and the encoders return how many
 * values had to be changed so. Rounding up to half an LSB past a limit (theta = float pi
 * is 180.000005 deg) is not counted. Counters saturate at their signal's maximum, as the
 * DBC defines them, and are not counted either. */
#ifndef ARMPOSE_CAN_PUBLISH_H
#define ARMPOSE_CAN_PUBLISH_H

#include <stdbool.h>
#include <stdint.h>

#include "hal_can.h"
#include "armpose/quaternion.h"

#define CAN_PUBLISH_POSTURE_FRAMES 5u
#define CAN_PUBLISH_STATUS_FRAMES 3u

/* The DBC's physical limits of the scaled signals (tests/test_can_publish.c holds them to
 * the generated range checks). */
#define CAN_PUBLISH_QUAT_LIMIT 1.0f
#define CAN_PUBLISH_ANGLE_LIMIT_DEG 180.0f
#define CAN_PUBLISH_BIAS_LIMIT_RADPS 0.32767f
#define CAN_PUBLISH_APP_STATE_LIMIT 4u /* AppState Fault, the table's last value */

typedef struct {
    quat_t shoulder; /* Q_s, upper arm in base; any sign, any nonzero norm */
    quat_t wrist;    /* Q_w, hand in forearm */
    float theta_rad[7];
    uint32_t estimator_flags; /* ESTIMATOR_FLAG_*: bits 0..15 are sent */
    uint8_t app_state;        /* the DBC's AppState values (app_state_t), 0..4 */
} can_posture_t;

typedef struct {
    vec3_t gyro_bias_radps;
    uint32_t rejected_can_frames;
    uint32_t rejected_samples;
    uint32_t lost_adc_frames;
    uint32_t incomplete_poses;
    /* sensor_frontend_convert's status word: channel faults (bits 0..13) and the front-end
     * flags (bits 16..23) are sent. */
    uint32_t frontend_status;
    bool pose_stale;
    bool pose_fault;
    bool config_from_flash;
    bool can_error_passive;
    bool can_bus_off_seen;
} can_status_t;

/* frames[0..4] = PostureShoulderQuat, PostureWristQuat, PostureAngles123, PostureAngles456,
 * PostureAngle7Flags, all with `counter` (low 4 bits). Returns the values changed. */
uint32_t can_publish_posture(const can_posture_t *posture, uint8_t counter,
                             hal_can_frame_t frames[CAN_PUBLISH_POSTURE_FRAMES]);
/* frames[0..2] = StatusBias, StatusCounters, StatusFaults, all with `counter`. */
uint32_t can_publish_status(const can_status_t *status, uint8_t counter,
                            hal_can_frame_t frames[CAN_PUBLISH_STATUS_FRAMES]);

#endif
