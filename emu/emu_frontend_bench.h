/* Cost of the sensor front end (firmware/sensor_frontend.c) on the emulated target: the raw
 * adc_* count sums of a session row through sensor_frontend_convert, timed with the
 * instruction counter. Measurement only: the replayed estimator takes the session's SI
 * columns, which is what the host build replays too. */
#ifndef ARMPOSE_EMU_FRONTEND_BENCH_H
#define ARMPOSE_EMU_FRONTEND_BENCH_H

#include <stdbool.h>
#include <stdint.h>

/* The reference board's front-end configuration (sensor_frontend_config_default). */
bool emu_frontend_init(void);
/* One frame of 14 sums (the adc_* column values in channel order). Returns false if a
 * value is not a count (a non-negative integer below 2^32); else *instructions is the cost
 * of the conversion. */
bool emu_frontend_step(const double sums[14], uint32_t *instructions);

#endif
