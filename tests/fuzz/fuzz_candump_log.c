/* Fuzz target: the candump -L log reader of armpose-sim's file mode (hal/host/
 * host_can_log.c), run as the simulator runs it: the log opened against a short ADC
 * session (host_sampling.c, log pacing), its frames taken through hal_can_receive between
 * the session's frames.
 *
 * Input: two header bytes, then the log's bytes (written to a temporary file, since the
 * reader opens a path; it reads it twice through the stream it opened).
 *   header[0] bits 0..1  acceptance filters: 0 and 3 the board's (0x100, 0x101, 0x080),
 *                        1 everything, 2 one filter (id header[1] << 3, mask 0x7f8)
 *             bits 2..7  session rows - 1 (1..64)
 *   header[1]            bits 0..1 the row period: 1 ms, 100 us, 1 s, 250 ms; with
 *                        filter 2 also the filter's identifier
 *
 * Checked, whatever the bytes:
 *   - open either succeeds or fails with "PATH:LINE: ..." (LINE a line of the log that
 *     starts with '(', one too long, or one with a NUL byte), or "PATH: ..." for a file
 *     error;
 *   - every frame handed over is a classic data frame (11-bit identifier, at most 8 bytes,
 *     the bytes past its length zero) that the filters pass, and is the frame of a line of
 *     the log, later in the log than the previous frame's line (the line's frame text with
 *     '.' separators dropped, as host_can_log_format would write it; nothing after a NUL
 *     byte counts, so a frame read from behind one is caught);
 *   - frames handed over, filtered and error frames never outnumber the log's frame lines;
 *   - the session always moves on: every row is released, one per pass with no stall,
 *     in order, at its time;
 *   - a reader that failed gives no more frames, and says "PATH:LINE: ..." as open does;
 *   - every message is printable ASCII (the reader quotes nothing of the log in them). */
#define _POSIX_C_SOURCE 200809L

#include <ctype.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "fuzz_target.h"
#include "hal_can.h"
#include "hal_sampling.h"
#include "host_hal.h"
#include "session_reader.h"

#define ROWS_MAX 64u
#define LOG_LINE_BYTES 512u /* host_can_log.c's line buffer, terminator included */

static char path[64];
static char session_text[1024u + ROWS_MAX * 128u];

/* The log's lines, split at '\n' here rather than by the reader. */
typedef struct {
    const char *text;
    size_t length; /* up to the first NUL or the end of the line */
    size_t full;   /* up to the end of the line, '\n' not counted */
} line_t;

static line_t lines[1u << 15];
static size_t line_count;

/* The path appears in the reader's messages, which escape what is not plain: a TMPDIR
 * with anything else in it would not be found there as written. */
static bool plain_directory(const char *dir)
{
    if (dir == NULL || dir[0] != '/' || strlen(dir) >= 30u) {
        return false;
    }
    for (const char *p = dir; *p != '\0'; p++) {
        if (!isalnum((unsigned char)*p) && strchr("/._-", *p) == NULL) {
            return false;
        }
    }
    return true;
}

/* A new file holding the log, named in path. */
static void write_file(const char *text, size_t size)
{
    const char *dir = getenv("TMPDIR");
    (void)snprintf(path, sizeof path, "%s/armpose-fuzz-candump-XXXXXX",
                   plain_directory(dir) ? dir : "/tmp");
    int fd = mkstemp(path);
    FUZZ_CHECK(fd >= 0);
    FILE *f = fdopen(fd, "wb");
    FUZZ_CHECK(f != NULL);
    FUZZ_CHECK(fwrite(text, 1, size, f) == size);
    FUZZ_CHECK(fclose(f) == 0);
}

static bool split(const char *text, size_t size)
{
    line_count = 0;
    size_t start = 0;
    while (start < size) {
        if (line_count == sizeof lines / sizeof lines[0]) {
            return false;
        }
        const char *newline = memchr(text + start, '\n', size - start);
        size_t end = newline != NULL ? (size_t)(newline - text) : size;
        const char *nul = memchr(text + start, '\0', end - start);
        lines[line_count++] = (line_t){
            text + start, nul != NULL ? (size_t)(nul - (text + start)) : end - start, end - start};
        start = end + 1;
    }
    return true;
}

static bool printable(const char *message)
{
    for (const char *p = message; *p != '\0'; p++) {
        if ((unsigned char)*p < 0x20u || (unsigned char)*p > 0x7eu) {
            return false;
        }
    }
    return true;
}

/* FUZZ_CHECK that shows the message it judges. */
#define MESSAGE_CHECK(cond, message)                   \
    do {                                               \
        if (!(cond)) {                                 \
            fprintf(stderr, "message: %s\n", message); \
            FUZZ_CHECK(cond);                          \
        }                                              \
    } while (0)

/* "PATH:LINE: ..." about a line of the log: one the reader parses (starting with '('), one
 * too long, or one with a NUL byte; or "PATH: ..." about the file. */
static void check_line_message(const char *message)
{
    MESSAGE_CHECK(printable(message), message);
    size_t n = strlen(path);
    MESSAGE_CHECK(strncmp(message, path, n) == 0 && message[n] == ':', message);
    const char *p = message + n + 1;
    if (*p == ' ') {
        return;
    }
    unsigned long line = 0;
    MESSAGE_CHECK(isdigit((unsigned char)*p), message);
    while (isdigit((unsigned char)*p)) {
        line = line * 10u + (unsigned long)(*p++ - '0');
        MESSAGE_CHECK(line <= line_count, message);
    }
    MESSAGE_CHECK(p[0] == ':' && p[1] == ' ' && line >= 1u, message);
    const line_t *l = &lines[line - 1u];
    if (strstr(p, "line too long") != NULL) {
        MESSAGE_CHECK(l->full >= LOG_LINE_BYTES - 1u, message);
    } else if (strstr(p, "NUL byte") != NULL) {
        MESSAGE_CHECK(l->length < l->full, message);
    } else {
        MESSAGE_CHECK(l->length > 0u && l->text[0] == '(', message);
    }
}

/* The frame text of a log line ("(TIME) IFACE FRAME ..."), '.' dropped, hex in upper case,
 * into out; false when the line has none. */
static bool frame_text(const line_t *l, char *out, size_t out_size)
{
    const char *p = memchr(l->text, ' ', l->length);
    if (p == NULL) {
        return false;
    }
    const char *end = l->text + l->length;
    p = memchr(p + 1, ' ', (size_t)(end - p - 1));
    if (p == NULL) {
        return false;
    }
    p++;
    size_t used = 0;
    for (; p < end && *p != ' ' && *p != '\r'; p++) {
        if (*p == '.') {
            continue;
        }
        if (used + 1u >= out_size) {
            return false;
        }
        out[used++] = (char)toupper((unsigned char)*p);
    }
    out[used] = '\0';
    return true;
}

/* Past the line of the previous frame, the next line that has this frame; the line after
 * it from then on. */
static size_t find_frame(size_t from, const hal_can_frame_t *frame)
{
    char want[HOST_CAN_LOG_LINE_MAX + 1u];
    size_t length = host_can_log_format(want, 0u, "x", frame);
    const char *hash_text = memchr(want, ')', length);
    FUZZ_CHECK(hash_text != NULL);
    const char *wanted = hash_text + 4; /* past ") x " */
    size_t i = from;
    for (; i < line_count; i++) {
        char have[LOG_LINE_BYTES];
        if (lines[i].length > 0u && lines[i].text[0] == '(' &&
            frame_text(&lines[i], have, sizeof have) && strcmp(have, wanted) == 0) {
            break;
        }
    }
    const bool frame_from_a_later_line = i < line_count;
    FUZZ_CHECK(frame_from_a_later_line);
    return i + 1u;
}

static void write_session(unsigned rows, uint32_t period_us)
{
    size_t used = (size_t)snprintf(session_text, sizeof session_text,
                                   "t,wrist_x,wrist_y,wrist_z,hand_q0,hand_q1,hand_q2,hand_q3");
    for (unsigned ch = 0; ch < SESSION_ADC_COLUMNS; ch++) {
        used += (size_t)snprintf(session_text + used, sizeof session_text - used, ",%s",
                                 session_adc_column_name(ch));
    }
    for (unsigned r = 0; r < rows; r++) {
        uint64_t us = 500000u + (uint64_t)r * period_us;
        used += (size_t)snprintf(session_text + used, sizeof session_text - used,
                                 "\n%lu.%06lu,0.3,0.1,-0.2,1,0,0,0", (unsigned long)(us / 1000000u),
                                 (unsigned long)(us % 1000000u));
        for (unsigned ch = 0; ch < SESSION_ADC_COLUMNS; ch++) {
            used += (size_t)snprintf(session_text + used, sizeof session_text - used, ",%u",
                                     8000u + ch);
        }
    }
    FUZZ_CHECK(used + 1u < sizeof session_text);
    session_text[used++] = '\n';
    session_text[used] = '\0';
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static const uint32_t periods_us[4] = {1000u, 100u, 1000000u, 250000u};
    host_can_set_reporting("fuzz", true);
    fuzz_input_t in = {data, size, 0};
    uint8_t h0 = fuzz_u8(&in);
    uint8_t h1 = fuzz_u8(&in);
    const char *log_text = (const char *)data + in.at;
    size_t log_size = size - in.at;
    if (!split(log_text, log_size)) {
        return 0; /* more lines than the model keeps */
    }
    size_t frame_lines = 0;
    for (size_t i = 0; i < line_count; i++) {
        frame_lines += lines[i].length > 0u && lines[i].text[0] == '(';
    }

    unsigned rows = 1u + (h0 >> 2);
    write_session(rows, periods_us[h1 & 3u]);
    FILE *session = fmemopen(session_text, strlen(session_text), "r");
    FUZZ_CHECK(session != NULL);
    session_reader_t reader;
    FUZZ_CHECK(session_reader_open_mode(&reader, session, "session", SESSION_MODE_ADC) ==
               SESSION_OK);
    const host_pacing_t pacing = {.mode = HOST_PACE_LOG};
    char error[HOST_ERROR_MAX];
    FUZZ_CHECK(host_sampling_open(&reader, &pacing, error));

    write_file(log_text, log_size);
    host_can_log_t *log = host_can_log_open(path, host_sampling_first_time_us(), error);
    /* The reader keeps its stream open: the name can go now, so that a crash leaves no
     * file behind. */
    (void)unlink(path);
    if (log == NULL) {
        check_line_message(error);
    } else {
        hal_can_filter_t filters[3] = {{0x100u, 0x7ffu}, {0x101u, 0x7ffu}, {0x080u, 0x7ffu}};
        uint32_t filter_count = 3u;
        if ((h0 & 3u) == 1u) {
            filters[0] = (hal_can_filter_t){0u, 0u};
            filter_count = 1u;
        } else if ((h0 & 3u) == 2u) {
            filters[0] = (hal_can_filter_t){((uint32_t)h1 << 3) & 0x7ffu, 0x7f8u};
            filter_count = 1u;
        }
        host_can_select(&host_can_log_backend, log);
        FUZZ_CHECK(hal_can_start(1000000u, filters, filter_count) == HAL_OK);
        FUZZ_CHECK(hal_sampling_start(1000u, 4u) == HAL_OK);
        const host_can_counts_t before = *host_can_counts();

        size_t next_line = 0;
        uint32_t delivered = 0;
        uint32_t released = 0;
        uint64_t last_time_us = 0;
        bool failed_seen = false;
        for (unsigned pass = 0;; pass++) {
            FUZZ_CHECK(pass <= rows); /* one row a pass: nothing stalls */
            hal_can_frame_t frame;
            while (hal_can_receive(&frame)) {
                FUZZ_CHECK(!failed_seen);
                FUZZ_CHECK(frame.id <= HAL_CAN_STANDARD_ID_MASK);
                FUZZ_CHECK(frame.dlc <= HAL_CAN_MAX_DLC);
                for (unsigned b = frame.dlc; b < HAL_CAN_MAX_DLC; b++) {
                    FUZZ_CHECK(frame.data[b] == 0u);
                }
                FUZZ_CHECK(host_can_accepts(frame.id));
                next_line = find_frame(next_line, &frame);
                delivered++;
                FUZZ_CHECK(delivered <= frame_lines);
                const char *message;
                failed_seen = host_can_log_failed(log, &message);
            }
            const char *message;
            failed_seen = failed_seen || host_can_log_failed(log, &message);
            hal_adc_frame_t adc;
            if (hal_sampling_take(&adc)) {
                released++;
                FUZZ_CHECK(adc.sequence == released);
                FUZZ_CHECK(adc.time_us ==
                           500000u + (uint64_t)(released - 1u) * periods_us[h1 & 3u]);
                FUZZ_CHECK(released == 1u || adc.time_us > last_time_us);
                last_time_us = adc.time_us;
            } else {
                FUZZ_CHECK(host_sampling_finished());
                break;
            }
        }
        FUZZ_CHECK(released == rows);
        const host_can_counts_t *after = host_can_counts();
        FUZZ_CHECK(after->received - before.received == delivered);
        FUZZ_CHECK((uint64_t)delivered + (after->filtered - before.filtered) +
                       (after->error_frames - before.error_frames) <=
                   frame_lines);
        const char *message;
        if (host_can_log_failed(log, &message)) {
            check_line_message(message);
        }
        host_can_log_close(log);
    }
    session_reader_close(&reader);
    fclose(session);
    return 0;
}
