/* Posture CSV rows for the emulated target: see emu_format.h. */
#include "emu_format.h"

#include <math.h>

#include "number_text.h"

/* Rounded |value| * 10^decimals at or beyond this is refused: 19 digits at most. */
#define RANGE_LIMIT 9.0e18

size_t emu_format_value(char *out, double value, unsigned decimals)
{
    double scale = 1.0;
    unsigned i;
    if (decimals > NUMBER_TEXT_DECIMALS_MAX) {
        decimals = NUMBER_TEXT_DECIMALS_MAX;
    }
    for (i = 0; i < decimals; i++) {
        scale *= 10.0; /* exact */
    }
    /* Near the limit the product's rounding is far below one unit: the same test as on the
     * rounded scaled value. */
    if (isfinite(value) && !(fabs(value) * scale < RANGE_LIMIT)) {
        return 0;
    }
    return number_text_format_fixed(out, value, decimals);
}

/* ",value"; false if out of range. */
static bool put_value(char *out, size_t *n, double value, unsigned decimals, uint32_t *nonfinite)
{
    size_t length;
    if (!isfinite(value)) {
        (*nonfinite)++;
    }
    out[*n] = ',';
    length = emu_format_value(out + *n + 1, value, decimals);
    *n += 1 + length;
    return length > 0;
}

size_t emu_format_row(char *out, double t, const estimator_output_t *o, uint32_t *nonfinite)
{
    const float values[22] = {
        o->qs.w,
        o->qs.x,
        o->qs.y,
        o->qs.z,
        o->qe.w,
        o->qe.x,
        o->qe.y,
        o->qe.z,
        o->qw.w,
        o->qw.x,
        o->qw.y,
        o->qw.z,
        o->theta_rad[0],
        o->theta_rad[1],
        o->theta_rad[2],
        o->theta_rad[3],
        o->theta_rad[4],
        o->theta_rad[5],
        o->theta_rad[6],
        o->gyro_bias_radps.x,
        o->gyro_bias_radps.y,
        o->gyro_bias_radps.z,
    };
    size_t n;
    size_t i;
    bool ok;

    if (!isfinite(t)) {
        (*nonfinite)++;
    }
    n = emu_format_value(out, t, EMU_TIME_DECIMALS);
    ok = n > 0;
    for (i = 0; i < sizeof values / sizeof values[0]; i++) {
        ok = put_value(out, &n, (double)values[i], EMU_VALUE_DECIMALS, nonfinite) && ok;
    }
    out[n++] = ',';
    n += number_text_format_unsigned(out + n, o->flags);
    out[n++] = '\n';
    return ok ? n : 0;
}
