/* Sensor front end of the reference board (docs/method.md): ADC count sums in, the SI
 * part of an estimator_sample_t out, with calibration, saturation and channel-fault detection.
 *
 * Per 1 kHz sample the ADC delivers, for each of 14 channels, the sum of N 12-bit conversions
 * (N = oversample). With m = sum / N + 0.5 (a conversion floors its input, so the middle of a
 * code is code + 0.5) and k = vref / 4096 / divider (sensor volts per code):
 *   ADXL203 chip axis  u = (m k - zero_v) / v_per_g * g              (m/s^2)
 *   ADXRS150 axis      u = (ref_v / v_per_dps) (m_rate / m_ref - 1)  (deg/s -> rad/s)
 * The gyro is decoded against its own digitised REF pin, so its null needs neither the supply
 * nor the ADC reference. Calibration follows each chip axis: s = scale (u - offset); the
 * redundant x chip of a point is averaged with the first (x = (s_x + s_x2) / 2); then each
 * triad is rotated into the upper-arm axes: out = alignment * (s_x, s_y, s_z).
 *
 * Portable C99, float, no allocation, no globals: the caller owns the state. */
#ifndef ARMPOSE_SENSOR_FRONTEND_H
#define ARMPOSE_SENSOR_FRONTEND_H

#include <stdbool.h>
#include <stdint.h>

#include "armpose/check_result.h"
#include "armpose/estimator.h"

#define SENSOR_FRONTEND_ADC_CODES 4096u    /* 12-bit converter */
#define SENSOR_FRONTEND_MAX_OVERSAMPLE 64u /* keeps every sum below 2^24: exact in float */

/* Sensor channels, in the order of the simulator's adc_* columns. */
typedef enum {
    SENSOR_CHANNEL_ACC_A_X = 0,
    SENSOR_CHANNEL_ACC_A_Y,
    SENSOR_CHANNEL_ACC_A_Z,
    SENSOR_CHANNEL_ACC_A_X2,
    SENSOR_CHANNEL_ACC_B_X,
    SENSOR_CHANNEL_ACC_B_Y,
    SENSOR_CHANNEL_ACC_B_Z,
    SENSOR_CHANNEL_ACC_B_X2,
    SENSOR_CHANNEL_GYRO_X,
    SENSOR_CHANNEL_GYRO_Y,
    SENSOR_CHANNEL_GYRO_Z,
    SENSOR_CHANNEL_GYRO_REF_X,
    SENSOR_CHANNEL_GYRO_REF_Y,
    SENSOR_CHANNEL_GYRO_REF_Z,
    SENSOR_CHANNEL_COUNT
} sensor_channel_t;

/* One accelerometer point: per chip axis in channel order (x, y, z, x2), then the triad. */
typedef struct {
    float offset_mps2[4];
    float scale[4];        /* nonzero; negative flips an axis */
    float alignment[3][3]; /* row-major, chip axes -> upper-arm axes */
} sensor_accel_calibration_t;

typedef struct {
    float offset_radps[3];
    float scale[3];
    float alignment[3][3];
} sensor_gyro_calibration_t;

typedef struct {
    /* channel_map[sensor channel] = index into the counts[] array of a frame; a permutation
     * of 0..13, so that rewiring the ADC scan is a configuration change. */
    uint8_t channel_map[SENSOR_CHANNEL_COUNT];
    uint32_t oversample; /* conversions summed per sample, 1..64 */

    float adc_vref_v;
    float accel_divider; /* ADC volts per sensor volt (2:3 on the reference board) */
    float gyro_divider;  /* shared by rate and REF pins, so it cancels in the ratio */

    /* ADXL203, ratiometric: give the zero and the sensitivity at the board's supply. */
    float accel_zero_v;
    float accel_v_per_g;
    float accel_range_g;
    float gravity_mps2;

    /* ADXRS150. gyro_ref_v is the nominal REF voltage: the scale of the ratio decode and the
     * centre of the REF plausibility window. */
    float gyro_ref_v;
    float gyro_v_per_dps;
    float gyro_range_dps;
    float gyro_ref_tolerance; /* REF outside ref_v (1 +- this) faults its axis, 0..1 */

    /* Detection. A reading at saturation_fraction of its range counts as saturated: the chip
     * clips at the range and its output filter and noise keep a clipped reading just under
     * it (the estimator's gate uses the same fraction). */
    float saturation_fraction;        /* (0, 1] */
    uint32_t rail_margin_codes;       /* mean code <= this or >= 4095 - this is at a rail */
    uint32_t rail_window_samples;     /* consecutive samples at a rail before a fault */
    uint32_t constant_window_samples; /* consecutive repeated sums before a fault */

    sensor_accel_calibration_t accel_a;
    sensor_accel_calibration_t accel_b;
    sensor_gyro_calibration_t gyro;
} sensor_frontend_config_t;

typedef enum {
    SENSOR_FRONTEND_OK = 0,
    SENSOR_FRONTEND_ERROR_NULL,
    SENSOR_FRONTEND_ERROR_NOT_FINITE,
    SENSOR_FRONTEND_ERROR_OVERSAMPLE,
    SENSOR_FRONTEND_ERROR_CHANNEL_MAP,
    SENSOR_FRONTEND_ERROR_SENSOR,      /* ADC or sensor model: a non-positive value, ... */
    SENSOR_FRONTEND_ERROR_CALIBRATION, /* zero scale, offset beyond the range, singular
                                          * alignment */
    SENSOR_FRONTEND_ERROR_DETECTION,   /* fraction, margin or window out of bounds */
    SENSOR_FRONTEND_ERROR_DECODE_RANGE /* some count would decode beyond +-1e6 SI units */
} sensor_frontend_error_t;

/* Status word returned by sensor_frontend_convert. Bits 0..13: channel c is faulted
 * (SENSOR_FRONTEND_CHANNEL_FAULT(c)): stuck within the rail margin for rail_window_samples,
 * or a sum equal to its predecessor for constant_window_samples consecutive samples (real
 * signals carry ADC noise), or, for a REF pin, outside its plausibility window (at once).
 * A channel bit clears on the first sample without its condition. */
#define SENSOR_FRONTEND_CHANNEL_FAULT(channel) (1u << (channel))
#define SENSOR_FRONTEND_CHANNEL_FAULTS 0x3fffu
enum {
    SENSOR_FRONTEND_ACCEL_SATURATED = 1u << 16, /* a used chip axis at a rail or its range */
    SENSOR_FRONTEND_GYRO_SATURATED = 1u << 17,  /* a gyro axis at a rail or its range */
    SENSOR_FRONTEND_ACCEL_FAULT = 1u << 18,     /* a point lost an axis: accel unusable */
    SENSOR_FRONTEND_GYRO_FAULT = 1u << 19,      /* a gyro axis is unusable (rate or REF) */
    SENSOR_FRONTEND_REF_IMPLAUSIBLE = 1u << 20, /* a REF pin outside its window */
    SENSOR_FRONTEND_REDUNDANCY_LOST = 1u << 21, /* one x chip faulted, its partner used alone */
    SENSOR_FRONTEND_COUNT_INVALID = 1u << 22,   /* a sum above N * 4095, clamped to it */
    SENSOR_FRONTEND_NOT_READY = 1u << 23        /* not initialised, or a NULL argument */
};

typedef struct {
    /* Derived at init: the per-sample path is integer compares and one multiply-add per
     * accelerometer axis, one division per gyro axis. */
    uint8_t channel_map[SENSOR_CHANNEL_COUNT];
    uint32_t max_sum;      /* N * 4095 */
    uint32_t live_low_sum; /* off both rails: live_low <= sum < live_low + span */
    uint32_t live_span;
    uint32_t ref_low_sum; /* plausible REF: low <= sum <= low + span */
    uint32_t ref_span;
    uint16_t rail_window;
    uint16_t constant_window;
    /* Accelerometer chip axis c: s = gain (float(sum - zero_int) - zero_frac). The zero code
     * is split so that the large integer part cancels exactly. */
    int32_t accel_zero_int[8];
    float accel_zero_frac[8];
    float accel_gain[8];
    float accel_alignment[2][3][3];
    float accel_limit_mps2;
    /* Gyro axis i: s = gain (sum_rate - sum_ref) / (sum_ref + N / 2) - bias. */
    float gyro_gain[3];
    float gyro_bias[3];
    float half_oversample;
    float gyro_alignment[3][3];
    uint8_t gyro_dependency[3]; /* bit j set: output axis i reads gyro axis j */
    float gyro_limit_radps;
    float gyro_fault_radps; /* what an unusable gyro axis reads: its full range */
    /* Run time. */
    uint32_t previous[SENSOR_CHANNEL_COUNT];
    uint16_t rail_run[SENSOR_CHANNEL_COUNT];
    uint16_t constant_run[SENSOR_CHANNEL_COUNT];
    bool ready;
} sensor_frontend_t;

/* The reference board, exactly as armpose.simulate.decode: identity map, N = 4, 3.3 V ADC
 * behind 2:3 dividers, nominal ADXL203/ADXRS150 figures, identity calibration. */
void sensor_frontend_config_default(sensor_frontend_config_t *config);
/* Checks every field (finite, bounds, permutation, and that no count can decode beyond
 * +-1e6 SI units, so that the output can never overflow). */
sensor_frontend_error_t sensor_frontend_config_validate(const sensor_frontend_config_t *config);
const char *sensor_frontend_error_string(sensor_frontend_error_t error);

/* Validates the configuration, derives the per-sample constants and resets the detectors;
 * on error the state is left not ready (convert then reports NOT_READY). */
ARMPOSE_CHECK_RESULT
sensor_frontend_error_t sensor_frontend_init(sensor_frontend_t *frontend,
                                             const sensor_frontend_config_t *config);
/* Forget the fault detectors' history, keeping the configuration. */
void sensor_frontend_reset(sensor_frontend_t *frontend);

/* One frame of 14 count sums (ADC order) -> out->accel_a_mps2, accel_b_mps2, gyro_radps and
 * sensor_flags; dt, wrist and hand are left to the caller. Returns the status word.
 *
 * sensor_flags gets ESTIMATOR_FLAG_ACCEL_SATURATED for a saturated or faulted accelerometer
 * (the estimator's gate then holds the attitude update back) and
 * ESTIMATOR_FLAG_GYRO_SATURATED for a saturated or faulted gyro axis. The output is always
 * finite. An unusable gyro axis (its rate or REF channel faulted) is never decoded: every
 * output axis that reads it is set to +gyro range, the value the estimator's per-axis
 * saturation test leaves out of the gyro update (the estimator's gyro_range_radps must not
 * exceed this front end's range). A faulted redundant x chip is dropped and its partner used
 * alone; any other faulted accelerometer channel leaves its decoded (finite) value in place
 * and raises ACCEL_FAULT. Without a ready state or with a NULL argument the output (if any)
 * is zero acceleration, the fault rate and both flags. */
uint32_t sensor_frontend_convert(sensor_frontend_t *frontend,
                                 const uint32_t counts[SENSOR_CHANNEL_COUNT],
                                 estimator_sample_t *out);

#endif
