/* Front-end cost on the emulated target: see emu_frontend_bench.h. */
#include "emu_frontend_bench.h"

#include "emu_counter.h"
#include "armpose/sensor_frontend.h"

static sensor_frontend_t frontend;

bool emu_frontend_init(void)
{
    sensor_frontend_config_t config;
    sensor_frontend_config_default(&config);
    return sensor_frontend_init(&frontend, &config) == SENSOR_FRONTEND_OK;
}

bool emu_frontend_step(const double sums[14], uint32_t *instructions)
{
    uint32_t counts[SENSOR_CHANNEL_COUNT];
    estimator_sample_t sample = {0};
    uint32_t start;
    unsigned i;

    for (i = 0; i < SENSOR_CHANNEL_COUNT; i++) {
        double value = sums[i];
        if (!(value >= 0.0 && value < 4294967296.0) || value != (double)(uint32_t)value) {
            return false;
        }
        counts[i] = (uint32_t)value;
    }
    start = emu_counter_read();
    (void)sensor_frontend_convert(&frontend, counts, &sample);
    *instructions = emu_counter_read() - start;
    return true;
}
