/* Estimator speed in memory: a session is loaded once, then replayed through
 * estimator_update in rounds; the best round is reported. Prints `name: value unit` lines. */
#define _POSIX_C_SOURCE 200809L

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "armpose/estimator.h"
#include "session_reader.h"

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

int main(int argc, char **argv)
{
    if (argc != 2 && !(argc == 3 && strcmp(argv[2], "--once") == 0)) {
        fprintf(stderr,
                "usage: %s SESSION.csv [--once]\n"
                "  --once: one pass over the session, no timing (for instruction counts)\n",
                argv[0]);
        return 2;
    }
    FILE *file = fopen(argv[1], "r");
    if (file == NULL) {
        perror(argv[1]);
        return 1;
    }
    session_reader_t reader = {0};
    size_t count = 0, capacity = 0;
    estimator_sample_t *samples = NULL;
    session_status_t status = session_reader_open(&reader, file, argv[1]);
    double previous_t = 0.0;
    session_row_t row;
    while (status == SESSION_OK && (status = session_reader_next(&reader, &row)) == SESSION_OK) {
        if (count == capacity) {
            capacity = capacity ? 2 * capacity : 4096;
            estimator_sample_t *grown = realloc(samples, capacity * sizeof *samples);
            if (grown == NULL) {
                fprintf(stderr, "out of memory\n");
                return 1;
            }
            samples = grown;
        }
        row.sample.dt_s = count == 0 ? 0.0f : (float)(row.t - previous_t);
        previous_t = row.t;
        samples[count++] = row.sample;
    }
    if (status == SESSION_ERROR) {
        fprintf(stderr, "%s\n", session_reader_error(&reader)->message);
        return 1;
    }
    session_reader_close(&reader);
    fclose(file);
    if (count == 0) {
        fprintf(stderr, "%s: no samples\n", argv[1]);
        return 1;
    }

    estimator_config_t config;
    estimator_config_default(&config);
    static estimator_t estimator;
    estimator_output_t out;
    uint32_t checksum = 0;
    if (argc == 3) {
        if (estimator_init(&estimator, &config) != ESTIMATOR_OK) {
            return 1;
        }
        for (size_t i = 0; i < count; i++) {
            checksum += estimator_update(&estimator, &samples[i], &out);
        }
        printf("steps: %zu\n", count);
        return checksum == 0u;
    }
    /* Best of five rounds of at least 0.3 s: the figure a loaded 2-core VM can reproduce. */
    double best = 0.0;
    for (int round = 0; round < 5; round++) {
        size_t steps = 0;
        double start = now_s(), elapsed = 0.0;
        while (elapsed < 0.3) {
            if (estimator_init(&estimator, &config) != ESTIMATOR_OK) {
                return 1;
            }
            for (size_t i = 0; i < count; i++) {
                checksum += estimator_update(&estimator, &samples[i], &out);
            }
            steps += count;
            elapsed = now_s() - start;
        }
        double rate = (double)steps / elapsed;
        best = rate > best ? rate : best;
    }
    printf("host_estimator_steps_per_s: %.0f steps/s\n", best);
    printf("estimator_state_bytes: %zu bytes\n", sizeof estimator);
    fprintf(stderr, "(flag checksum %u)\n", (unsigned)checksum);
    free(samples);
    return 0;
}
