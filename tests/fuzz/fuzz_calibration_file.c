/* Fuzz target: the calibration file reader (host_sim/calibration_file.h) over a memory
 * stream. The input is the file's bytes.
 *
 * Checked, whatever the bytes:
 *   - a refused file has a message that is terminated inside its buffer, not empty, and
 *     printable ASCII: the reader quotes no byte of the file but the digits of a number;
 *   - an accepted file has every parameter finite, and written back by
 *     calibration_file_write and read again gives the same floats bit for bit (the writer's
 *     nine digits round-trip a float). */
#define _POSIX_C_SOURCE 200809L

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "calibration_file.h"
#include "fuzz_target.h"

static bool finite_parameters(const calibration_parameters_t *p)
{
    const float values[] = {p->upper_arm_m,       p->forearm_m,         p->shoulder_m.x,
                            p->shoulder_m.y,      p->shoulder_m.z,      p->mount.w,
                            p->mount.x,           p->mount.y,           p->mount.z,
                            p->accel_a_m.x,       p->accel_a_m.y,       p->accel_a_m.z,
                            p->accel_b_m.x,       p->accel_b_m.y,       p->accel_b_m.z,
                            p->gyro_bias_radps.x, p->gyro_bias_radps.y, p->gyro_bias_radps.z};
    size_t i;
    for (i = 0; i < sizeof values / sizeof values[0]; i++) {
        if (!isfinite(values[i])) {
            return false;
        }
    }
    return true;
}

static bool printable_message(const char *message)
{
    size_t n = strnlen(message, CALIBRATION_FILE_ERROR_MAX);
    size_t i;
    if (n == 0 || n == CALIBRATION_FILE_ERROR_MAX) {
        return false;
    }
    for (i = 0; i < n; i++) {
        if (message[i] < 0x20 || message[i] > 0x7e) {
            return false;
        }
    }
    return true;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static char written[8192];
    char error[CALIBRATION_FILE_ERROR_MAX];
    calibration_parameters_t parameters, again;
    calibration_result_t result;
    FILE *in;
    bool read;

    /* fmemopen of zero bytes fails on some C libraries: an empty file is a file too. */
    in = size > 0 ? fmemopen((void *)data, size, "rb") : fopen("/dev/null", "rb");
    FUZZ_CHECK(in != NULL);
    memset(error, 0x55, sizeof error);
    read = calibration_file_read(in, &parameters, error);
    (void)fclose(in);
    if (!read) {
        FUZZ_CHECK(printable_message(error));
        return 0;
    }
    FUZZ_CHECK(finite_parameters(&parameters));

    memset(&result, 0, sizeof result);
    result.value = parameters;
    result.uncertainty = parameters;
    in = fmemopen(written, sizeof written, "wb");
    FUZZ_CHECK(in != NULL);
    FUZZ_CHECK(calibration_file_write(in, &result));
    {
        long length = ftell(in);
        (void)fclose(in);
        FUZZ_CHECK(length > 0 && (size_t)length < sizeof written);
        in = fmemopen(written, (size_t)length, "rb");
    }
    FUZZ_CHECK(in != NULL);
    FUZZ_CHECK(calibration_file_read(in, &again, error));
    (void)fclose(in);
    FUZZ_CHECK(memcmp(&again, &parameters, sizeof again) == 0);
    return 0;
}
