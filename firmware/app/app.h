/* The board application's per-sample logic: front end, estimator, robot-pose supervision,
 * state machine, counters, output scheduling. No HAL calls: app_loop.c feeds it frames and
 * poses and sends what it asks for, so the same logic runs on the board, on the host and in
 * the tests.
 *
 * States:
 *   BOOT          before app_start
 *   WAITING_POSE  no robot pose yet: frames go through the front end (its fault detectors
 *                 need the history) but the estimator waits
 *   INITIALISING  the estimator's first second after a (re)start
 *   TRACKING
 *   FAULT         a front-end channel fault, or no robot pose for pose_fault_ms. The
 *                 estimator keeps running through a channel fault (it leaves unusable axes
 *                 out and the gate holds a faulted accelerometer back), and the output says
 *                 FAULT until the fault clears. A pose loss stops the estimator; the next
 *                 fresh pose restarts it.
 * A pose older than pose_stale_ms still drives the joints, gyro-only
 * (ESTIMATOR_INPUT_POSE_STALE). */
#ifndef ARMPOSE_APP_H
#define ARMPOSE_APP_H

#include <stdbool.h>
#include <stdint.h>

#include "app_settings.h"
#include "armpose/check_result.h"
#include "armpose/estimator.h"
#include "hal_sampling.h"
#include "armpose/sensor_frontend.h"

typedef enum {
    APP_STATE_BOOT = 0,
    APP_STATE_WAITING_POSE = 1,
    APP_STATE_INITIALISING = 2,
    APP_STATE_TRACKING = 3,
    APP_STATE_FAULT = 4
} app_state_t;

/* Why the state is FAULT (app_t.faults). */
enum {
    APP_FAULT_SENSOR = 1u << 0,   /* a front-end channel fault (ACCEL_FAULT, GYRO_FAULT) */
    APP_FAULT_POSE_LOST = 1u << 1 /* no robot pose for pose_fault_ms */
};

/* Every input the application dropped or could not use, by reason. Saturating: a counter
 * stops at its maximum instead of wrapping to a small, misleading number. */
typedef struct {
    uint32_t frames;              /* frames processed */
    uint32_t frames_lost;         /* gaps in the frame sequence or in time: frames the
                                       * loop was late for or the sampling chain dropped */
    uint32_t frames_out_of_order; /* a sequence or time not after the previous: dropped */
    uint32_t samples_rejected;    /* the estimator refused the sample (INPUT_REJECTED) */
    uint32_t samples_pose_stale;
    uint32_t samples_sensor_fault;
    uint32_t poses_received;
    uint32_t poses_out_of_order; /* time before the pose already held: dropped */
    uint32_t pose_losses;        /* entries into the pose-lost fault */
    uint32_t restarts;           /* estimator restarts (pose loss, gap) */
    uint32_t model_mismatches;   /* entries into MODEL_MISMATCH: a band slipped? */
} app_counters_t;

typedef struct {
    app_state_t state;
    uint32_t faults;
    uint32_t frontend_status;  /* sensor_frontend_convert's word for this frame */
    estimator_output_t output; /* the posture; repeats the last one while waiting */
    bool estimated;            /* the estimator ran on this frame */
    estimator_sample_t sample; /* what it was given (when estimated) */
    bool publish_posture;      /* at posture_rate_hz */
    bool publish_status;       /* at status_rate_hz */
} app_step_result_t;

typedef struct {
    app_settings_t settings;
    estimator_t estimator;
    sensor_frontend_t frontend;
    app_state_t state;
    uint32_t faults;
    app_counters_t counters;
    /* The robot pose: the newest received. */
    bool have_pose;
    vec3_t wrist_m;
    quat_t hand;
    uint64_t pose_time_us;
    /* The previous frame. */
    bool have_frame;
    uint32_t frame_sequence;
    uint64_t frame_time_us;
    estimator_output_t last_output;
    uint32_t posture_countdown;
    uint32_t status_countdown;
} app_t;

typedef enum {
    APP_OK = 0,
    APP_ERROR_SETTINGS, /* app_settings_validate refused them */
    APP_ERROR_INTERNAL  /* estimator or front end refused the derived config */
} app_error_t;

/* Configures from validated settings; the state is BOOT until app_start. On error the
 * application is unusable (state BOOT, steps do nothing but count). */
ARMPOSE_CHECK_RESULT
app_error_t app_init(app_t *app, const app_settings_t *settings);
void app_start(app_t *app);
/* New settings at run time (a configuration request). A change of geometry or calibration
 * re-initialises the estimator and front end (the estimator restarts from the next sample);
 * rates and timeouts take effect at once without a restart. Counters are kept. */
app_error_t app_reconfigure(app_t *app, const app_settings_t *settings);
/* Restart the estimator from the next sample (a "reset filter" request). */
void app_reset_filter(app_t *app);

/* A hand pose from the robot, stamped with when it arrived (hal_time_us). Poses are not
 * checked here: the estimator rejects the sample if the pose is absurd. */
void app_set_hand_pose(app_t *app, vec3_t wrist_m, quat_t hand, uint64_t time_us);
/* One ADC frame through front end, supervision and estimator. */
void app_step(app_t *app, const hal_adc_frame_t *frame, app_step_result_t *result);

const char *app_state_name(app_state_t state);

#endif
