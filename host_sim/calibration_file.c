/* The calibration file: writing, and a strict reader of the part the estimator needs. */
#include "calibration_file.h"

#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>

/* A calibration file is a few hundred bytes; anything this large is not one. */
#define FILE_MAX 65536u
#define DEPTH_MAX 32u

/* JSON has no infinity: an unknown uncertainty is null. */
static int print_number(FILE *out, float v)
{
    return isfinite(v) ? fprintf(out, "%.9g", (double)v) > 0 : fputs("null", out) >= 0;
}

static int print_vector(FILE *out, const char *key, const float *v, size_t n, const char *tail)
{
    size_t i;
    int ok = fprintf(out, "  \"%s\": [", key) > 0;
    for (i = 0; i < n; i++) {
        ok = ok && fputs(i > 0 ? ", " : "", out) >= 0 && print_number(out, v[i]);
    }
    return ok && fprintf(out, "]%s\n", tail) > 0;
}

static int print_parameters(FILE *out, const calibration_parameters_t *p, const char *indent,
                            const char *last_tail)
{
    float shoulder[3] = {p->shoulder_m.x, p->shoulder_m.y, p->shoulder_m.z};
    float mount[4] = {p->mount.w, p->mount.x, p->mount.y, p->mount.z};
    float a[3] = {p->accel_a_m.x, p->accel_a_m.y, p->accel_a_m.z};
    float b[3] = {p->accel_b_m.x, p->accel_b_m.y, p->accel_b_m.z};
    float bias[3] = {p->gyro_bias_radps.x, p->gyro_bias_radps.y, p->gyro_bias_radps.z};
    int ok = fprintf(out, "%s  \"upper_arm_m\": ", indent) > 0 &&
             print_number(out, p->upper_arm_m) &&
             fprintf(out, ",\n%s  \"forearm_m\": ", indent) > 0 &&
             print_number(out, p->forearm_m) && fputs(",\n", out) >= 0;
    ok = ok && fputs(indent, out) >= 0 && print_vector(out, "shoulder_m", shoulder, 3, ",");
    ok = ok && fputs(indent, out) >= 0 && print_vector(out, "mount", mount, 4, ",");
    ok = ok && fputs(indent, out) >= 0 && print_vector(out, "accel_a_m", a, 3, ",");
    ok = ok && fputs(indent, out) >= 0 && print_vector(out, "accel_b_m", b, 3, ",");
    return ok && fputs(indent, out) >= 0 &&
           print_vector(out, "gyro_bias_radps", bias, 3, last_tail);
}

bool calibration_file_write(FILE *out, const calibration_result_t *result)
{
    uint32_t bit;
    bool first = true;
    int ok = fputs("{\n", out) >= 0 && print_parameters(out, &result->value, "", ",");
    ok = ok && fputs("  \"uncertainty\": {\n", out) >= 0 &&
         print_parameters(out, &result->uncertainty, "  ", "") && fputs("  },\n", out) >= 0;
    ok = ok && fprintf(out, "  \"quality\": {\"verdict\": \"%s\", \"reasons\": [",
                       calibration_good(result) ? "good" : "poor") > 0;
    for (bit = 0; bit < CALIBRATION_REASON_COUNT; bit++) {
        if ((result->reasons & (1u << bit)) != 0u) {
            ok = ok && fprintf(out, "%s\"%s\"", first ? "" : ", ",
                               calibration_reason_text(1u << bit)) > 0;
            first = false;
        }
    }
    ok = ok &&
         fprintf(out, "]},\n  \"samples_used\": %lu\n}\n", (unsigned long)result->samples_used) > 0;
    return ok && !ferror(out);
}

/* ---------------------------------------------------------------- reading */

typedef struct {
    const char *text;
    size_t length;
    size_t at;
    char *error;
    bool failed;
} parser_t;

#if defined(__GNUC__)
__attribute__((format(printf, 2, 3)))
#endif
static bool
fail(parser_t *p, const char *format, ...)
{
    va_list args;
    size_t line = 1, i;
    int n;
    if (p->failed) {
        return false;
    }
    for (i = 0; i < p->at && i < p->length; i++) {
        line += p->text[i] == '\n';
    }
    n = snprintf(p->error, CALIBRATION_FILE_ERROR_MAX, "line %lu: ", (unsigned long)line);
    va_start(args, format);
    if (n > 0 && (size_t)n < CALIBRATION_FILE_ERROR_MAX) {
        (void)vsnprintf(p->error + n, CALIBRATION_FILE_ERROR_MAX - (size_t)n, format, args);
    }
    va_end(args);
    p->failed = true;
    return false;
}

static void skip_space(parser_t *p)
{
    while (p->at < p->length && (p->text[p->at] == ' ' || p->text[p->at] == '\t' ||
                                 p->text[p->at] == '\n' || p->text[p->at] == '\r')) {
        p->at++;
    }
}

static bool expect(parser_t *p, char c)
{
    skip_space(p);
    if (p->at >= p->length || p->text[p->at] != c) {
        return fail(p, "expected '%c'", c);
    }
    p->at++;
    return true;
}

/* A string; its raw (still escaped) bytes in [*start, *start + *length). */
static bool parse_string(parser_t *p, size_t *start, size_t *length)
{
    if (!expect(p, '"')) {
        return false;
    }
    *start = p->at;
    while (p->at < p->length && p->text[p->at] != '"') {
        unsigned char c = (unsigned char)p->text[p->at];
        if (c < 0x20u) {
            return fail(p, "control character in a string");
        }
        if (c == '\\') {
            p->at++;
            if (p->at >= p->length || strchr("\"\\/bfnrtu", p->text[p->at]) == NULL) {
                return fail(p, "bad escape in a string");
            }
        }
        p->at++;
    }
    if (p->at >= p->length) {
        return fail(p, "unterminated string");
    }
    *length = p->at - *start;
    p->at++;
    return true;
}

static bool is_digit(parser_t *p)
{
    return p->at < p->length && p->text[p->at] >= '0' && p->text[p->at] <= '9';
}

static bool parse_number(parser_t *p, float *value)
{
    char digits[64];
    size_t start;
    double parsed;
    skip_space(p);
    start = p->at;
    if (p->at < p->length && p->text[p->at] == '-') {
        p->at++;
    }
    if (!is_digit(p)) {
        return fail(p, "expected a number");
    }
    if (p->text[p->at] == '0') {
        p->at++;
    } else {
        while (is_digit(p)) {
            p->at++;
        }
    }
    if (p->at < p->length && p->text[p->at] == '.') {
        p->at++;
        if (!is_digit(p)) {
            return fail(p, "expected digits after '.'");
        }
        while (is_digit(p)) {
            p->at++;
        }
    }
    if (p->at < p->length && (p->text[p->at] == 'e' || p->text[p->at] == 'E')) {
        p->at++;
        if (p->at < p->length && (p->text[p->at] == '+' || p->text[p->at] == '-')) {
            p->at++;
        }
        if (!is_digit(p)) {
            return fail(p, "expected an exponent");
        }
        while (is_digit(p)) {
            p->at++;
        }
    }
    if (p->at - start >= sizeof digits) {
        return fail(p, "number too long");
    }
    memcpy(digits, p->text + start, p->at - start);
    digits[p->at - start] = '\0';
    parsed = strtod(digits, NULL);
    *value = (float)parsed;
    if (!isfinite(*value)) {
        return fail(p, "%s is not a finite number as a float", digits);
    }
    return true;
}

static bool skip_value(parser_t *p, unsigned depth);

static bool skip_members(parser_t *p, unsigned depth, char close, bool keyed)
{
    skip_space(p);
    if (p->at < p->length && p->text[p->at] == close) {
        p->at++;
        return true;
    }
    for (;;) {
        if (keyed) {
            size_t s, n;
            if (!parse_string(p, &s, &n) || !expect(p, ':')) {
                return false;
            }
        }
        if (!skip_value(p, depth + 1u)) {
            return false;
        }
        skip_space(p);
        if (p->at < p->length && p->text[p->at] == ',') {
            p->at++;
            continue;
        }
        return expect(p, close);
    }
}

static bool skip_value(parser_t *p, unsigned depth)
{
    static const char *const words[] = {"true", "false", "null"};
    size_t i;
    if (depth > DEPTH_MAX) {
        return fail(p, "nested too deeply");
    }
    skip_space(p);
    if (p->at >= p->length) {
        return fail(p, "expected a value");
    }
    switch (p->text[p->at]) {
        case '{':
            p->at++;
            return skip_members(p, depth, '}', true);
        case '[':
            p->at++;
            return skip_members(p, depth, ']', false);
        case '"': {
            size_t s, n;
            return parse_string(p, &s, &n);
        }
        default:
            break;
    }
    for (i = 0; i < sizeof words / sizeof words[0]; i++) {
        size_t n = strlen(words[i]);
        if (p->length - p->at >= n && strncmp(p->text + p->at, words[i], n) == 0) {
            p->at += n;
            return true;
        }
    }
    {
        float ignored;
        return parse_number(p, &ignored);
    }
}

static bool parse_numbers(parser_t *p, const char *key, float *values, size_t count)
{
    size_t i;
    skip_space(p);
    if (count == 1u) {
        return parse_number(p, values);
    }
    if (p->at >= p->length || p->text[p->at] != '[') {
        return fail(p, "%s: expected an array of %lu numbers", key, (unsigned long)count);
    }
    p->at++;
    for (i = 0; i < count; i++) {
        if (i > 0) {
            skip_space(p);
            if (p->at >= p->length || p->text[p->at] != ',') {
                return fail(p, "%s: expected %lu numbers", key, (unsigned long)count);
            }
            p->at++;
        }
        if (!parse_number(p, &values[i])) {
            return false;
        }
    }
    skip_space(p);
    if (p->at >= p->length || p->text[p->at] != ']') {
        return fail(p, "%s: expected %lu numbers", key, (unsigned long)count);
    }
    p->at++;
    return true;
}

bool calibration_file_read(FILE *in, calibration_parameters_t *parameters, char *error)
{
    static const struct {
        const char *key;
        size_t count;
    } keys[] = {{"upper_arm_m", 1}, {"forearm_m", 1}, {"shoulder_m", 3},     {"mount", 4},
                {"accel_a_m", 3},   {"accel_b_m", 3}, {"gyro_bias_radps", 3}};
    enum {
        KEYS = sizeof keys / sizeof keys[0]
    };
    static char text[FILE_MAX + 1u];
    float values[KEYS][4];
    bool seen[KEYS] = {false};
    parser_t p = {text, 0, 0, error, false};
    size_t i;

    p.length = fread(text, 1, sizeof text, in);
    if (ferror(in)) {
        (void)snprintf(error, CALIBRATION_FILE_ERROR_MAX, "%s", strerror(errno));
        return false;
    }
    if (p.length > FILE_MAX) {
        (void)snprintf(error, CALIBRATION_FILE_ERROR_MAX,
                       "larger than %u bytes: not a calibration file", FILE_MAX);
        return false;
    }
    if (memchr(text, '\0', p.length) != NULL) {
        (void)snprintf(error, CALIBRATION_FILE_ERROR_MAX, "a NUL byte: not a JSON file");
        return false;
    }
    if (!expect(&p, '{')) {
        return false;
    }
    skip_space(&p);
    if (p.at < p.length && p.text[p.at] == '}') {
        p.at++;
    } else {
        for (;;) {
            size_t start, length, k;
            if (!parse_string(&p, &start, &length) || !expect(&p, ':')) {
                return false;
            }
            for (k = 0; k < KEYS; k++) {
                if (strlen(keys[k].key) == length &&
                    strncmp(text + start, keys[k].key, length) == 0) {
                    break;
                }
            }
            if (k < KEYS) {
                if (seen[k]) {
                    return fail(&p, "key '%s' given twice", keys[k].key);
                }
                seen[k] = true;
                if (!parse_numbers(&p, keys[k].key, values[k], keys[k].count)) {
                    return false;
                }
            } else if (!skip_value(&p, 1u)) {
                return false;
            }
            skip_space(&p);
            if (p.at < p.length && p.text[p.at] == ',') {
                p.at++;
                continue;
            }
            if (!expect(&p, '}')) {
                return false;
            }
            break;
        }
    }
    skip_space(&p);
    if (p.at != p.length) {
        return fail(&p, "text after the object");
    }
    for (i = 0; i < KEYS; i++) {
        if (!seen[i]) {
            (void)snprintf(error, CALIBRATION_FILE_ERROR_MAX, "missing key '%s'", keys[i].key);
            return false;
        }
    }
    memset(parameters, 0, sizeof *parameters);
    parameters->upper_arm_m = values[0][0];
    parameters->forearm_m = values[1][0];
    parameters->shoulder_m = (vec3_t){values[2][0], values[2][1], values[2][2]};
    parameters->mount = (quat_t){values[3][0], values[3][1], values[3][2], values[3][3]};
    parameters->accel_a_m = (vec3_t){values[4][0], values[4][1], values[4][2]};
    parameters->accel_b_m = (vec3_t){values[5][0], values[5][1], values[5][2]};
    parameters->gyro_bias_radps = (vec3_t){values[6][0], values[6][1], values[6][2]};
    return true;
}
