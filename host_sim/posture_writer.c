/* Posture CSV writer: see posture_writer.h. */
#include "posture_writer.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "number_text.h"

#define BUFFER_BYTES (256u * 1024u)

static size_t put_value(char *out, double value, unsigned decimals, unsigned long *nonfinite)
{
    if (!isfinite(value) && nonfinite != NULL) {
        (*nonfinite)++;
    }
    out[0] = ',';
    return 1 + number_text_format_fixed(out + 1, value, decimals);
}

static size_t put_quat(char *out, quat_t q, unsigned long *nonfinite)
{
    size_t n = 0;
    n += put_value(out + n, (double)q.w, POSTURE_VALUE_DECIMALS, nonfinite);
    n += put_value(out + n, (double)q.x, POSTURE_VALUE_DECIMALS, nonfinite);
    n += put_value(out + n, (double)q.y, POSTURE_VALUE_DECIMALS, nonfinite);
    n += put_value(out + n, (double)q.z, POSTURE_VALUE_DECIMALS, nonfinite);
    return n;
}

size_t posture_format_row(char *out, double t, const estimator_output_t *output,
                          unsigned long *nonfinite)
{
    size_t n = 0;
    size_t i;

    if (!isfinite(t) && nonfinite != NULL) {
        (*nonfinite)++;
    }
    n += number_text_format_fixed(out, t, POSTURE_TIME_DECIMALS);
    n += put_quat(out + n, output->qs, nonfinite);
    n += put_quat(out + n, output->qe, nonfinite);
    n += put_quat(out + n, output->qw, nonfinite);
    for (i = 0; i < 7; i++) {
        n += put_value(out + n, (double)output->theta_rad[i], POSTURE_VALUE_DECIMALS, nonfinite);
    }
    n += put_value(out + n, (double)output->gyro_bias_radps.x, POSTURE_VALUE_DECIMALS, nonfinite);
    n += put_value(out + n, (double)output->gyro_bias_radps.y, POSTURE_VALUE_DECIMALS, nonfinite);
    n += put_value(out + n, (double)output->gyro_bias_radps.z, POSTURE_VALUE_DECIMALS, nonfinite);
    out[n++] = ',';
    n += number_text_format_unsigned(out + n, output->flags);
    out[n++] = '\n';
    return n;
}

static void set_failed(posture_writer_t *writer, int error_number)
{
    if (!writer->failed) {
        writer->failed = true;
        writer->error_number = error_number != 0 ? error_number : EIO;
    }
}

static bool drain(posture_writer_t *writer)
{
    if (writer->failed) {
        return false;
    }
    if (writer->used > 0) {
        errno = 0;
        if (fwrite(writer->buffer, 1, writer->used, writer->file) != writer->used) {
            set_failed(writer, errno);
            return false;
        }
        writer->used = 0;
    }
    return true;
}

bool posture_writer_open(posture_writer_t *writer, FILE *file)
{
    memset(writer, 0, sizeof *writer);
    writer->file = file;
    if (file == NULL) {
        set_failed(writer, EINVAL);
        return false;
    }
    writer->capacity = BUFFER_BYTES;
    writer->buffer = malloc(writer->capacity);
    if (writer->buffer == NULL) {
        set_failed(writer, ENOMEM);
        return false;
    }
    memcpy(writer->buffer, POSTURE_HEADER, sizeof POSTURE_HEADER - 1);
    writer->used = sizeof POSTURE_HEADER - 1;
    return true;
}

bool posture_writer_write(posture_writer_t *writer, double t, const estimator_output_t *output)
{
    if (writer->failed) {
        return false;
    }
    if (writer->capacity - writer->used < POSTURE_ROW_MAX && !drain(writer)) {
        return false;
    }
    writer->used +=
        posture_format_row(writer->buffer + writer->used, t, output, &writer->nonfinite_values);
    writer->rows++;
    return true;
}

bool posture_writer_flush(posture_writer_t *writer)
{
    if (!drain(writer)) {
        return false;
    }
    errno = 0;
    if (fflush(writer->file) != 0 || ferror(writer->file)) {
        set_failed(writer, errno);
        return false;
    }
    return true;
}

void posture_writer_close(posture_writer_t *writer)
{
    free(writer->buffer);
    writer->buffer = NULL;
    writer->used = 0;
    writer->capacity = 0;
}
