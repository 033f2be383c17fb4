/* The candump log backend of hal_can.h: frames come from a candump -L log, in its order, as
 * the virtual clock reaches their aligned times (host_hal.h); transmitted frames are
 * written as a candump -L log at the virtual time. The input is read one line ahead, so a
 * long log costs no memory; the alignment needs one look ahead to its first hand pose frame,
 * after which the file is rewound. The log is untrusted text: a NUL byte is an error of its
 * line, and its interface name is written out escaped (sim_text.h). */
#define _POSIX_C_SOURCE 200809L

#include <errno.h>
#include <inttypes.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#include "hal_time.h"
#include "hand_pose_link.h"
#include "host_hal.h"
#include "number_text.h"
#include "sim_text.h"

/* A CAN FD frame of 64 bytes is about 160; a line has at most LINE_MAX_BYTES - 2 bytes
 * before its line end. */
#define LINE_MAX_BYTES 512u
#define ERROR_FLAG 0x20000000u /* CAN_ERR_FLAG as candump prints it in an 8-digit id */
#define EXTENDED_MAX 0x1fffffffu

typedef enum {
    ENTRY_DATA = 0, /* classic data frame, 11-bit identifier */
    ENTRY_EXTENDED, /* classic data frame, 29-bit identifier */
    ENTRY_REMOTE,
    ENTRY_FD,
    ENTRY_ERROR /* id = the error class, data = the 8 bytes */
} entry_kind_t;

typedef struct {
    int64_t log_us;
    char iface[HOST_CAN_IFACE_MAX];
    entry_kind_t kind;
    hal_can_frame_t frame;
} entry_t;

struct host_can_log {
    FILE *in;
    char in_name[256];
    unsigned long line;
    FILE *out;
    int out_errno; /* of the first failed write, 0 if none */
    char out_iface[HOST_CAN_IFACE_MAX];
    char out_iface_text[HOST_CAN_IFACE_TEXT_MAX]; /* escaped, as it is written */
    int64_t offset_us;                            /* aligned time = log time + offset */
    bool have_next;
    entry_t next;
    bool eof;
    bool have_previous;
    int64_t previous_log_us;
    bool failed;
    char message[HOST_ERROR_MAX];
};

/* Bytes as hex pairs, optionally separated by '.', as candump's parser takes them. */
static const char *parse_data(const char *p, const char *end, uint8_t *data, size_t max,
                              size_t *count)
{
    *count = 0;
    while (p < end) {
        if (*p == '.') {
            p++;
            continue;
        }
        if (end - p < 2 || number_text_hex_digit(p[0]) < 0 || number_text_hex_digit(p[1]) < 0) {
            return "data bytes must be pairs of hex digits";
        }
        if (*count == max) {
            return max == HAL_CAN_MAX_DLC
                       ? "more than 8 data bytes in a classic CAN frame (CAN FD uses ##)"
                       : "more than 64 data bytes";
        }
        data[(*count)++] =
            (uint8_t)(number_text_hex_digit(p[0]) * 16 + number_text_hex_digit(p[1]));
        p += 2;
    }
    return NULL;
}

/* One log line into *e: NULL, or why it is not a candump -L line. */
static const char *parse_line(const char *text, entry_t *e)
{
    const char *p = text;
    if (*p++ != '(') {
        return "expected '(' and a timestamp";
    }
    uint64_t seconds = 0;
    size_t digits = 0;
    while (*p >= '0' && *p <= '9') {
        if (++digits > 12u) {
            return "timestamp out of range";
        }
        seconds = seconds * 10u + (uint64_t)(*p++ - '0');
    }
    if (digits == 0 || *p++ != '.') {
        return "timestamp must be SECONDS.MICROSECONDS";
    }
    uint64_t micro = 0;
    for (digits = 0; digits < 6u; digits++) {
        if (p[digits] < '0' || p[digits] > '9') {
            return "timestamp must have exactly 6 digits after the point";
        }
        micro = micro * 10u + (uint64_t)(p[digits] - '0');
    }
    p += 6;
    if (*p++ != ')' || *p++ != ' ') {
        return "timestamp must have exactly 6 digits after the point, then ') '";
    }
    e->log_us = (int64_t)(seconds * 1000000u + micro);

    const char *iface = p;
    while (*p != '\0' && *p != ' ') {
        p++;
    }
    size_t iface_length = (size_t)(p - iface);
    if (iface_length == 0 || iface_length >= HOST_CAN_IFACE_MAX || *p != ' ') {
        return "expected an interface name (1 to 15 characters) and a frame";
    }
    memcpy(e->iface, iface, iface_length);
    e->iface[iface_length] = '\0';
    p++;

    const char *frame = p;
    while (*p != '\0' && *p != ' ') {
        p++;
    }
    const char *frame_end = p;
    /* candump -x adds R or T (received, transmitted) after the frame. */
    while (*p == ' ') {
        p++;
        if ((*p == 'R' || *p == 'T') && (p[1] == ' ' || p[1] == '\0')) {
            p++;
        } else if (*p != '\0') {
            return "unexpected text after the frame";
        }
    }

    const char *hash = memchr(frame, '#', (size_t)(frame_end - frame));
    if (hash == NULL) {
        return "frame must be ID#DATA";
    }
    size_t id_digits = (size_t)(hash - frame);
    uint32_t id = 0;
    for (size_t i = 0; i < id_digits; i++) {
        int d = number_text_hex_digit(frame[i]);
        if (d < 0) {
            return "identifier must be hex digits";
        }
        id = id * 16u + (uint32_t)d;
    }
    memset(&e->frame, 0, sizeof e->frame);
    if (id_digits == 3u) {
        if (id > HAL_CAN_STANDARD_ID_MASK) {
            return "11-bit identifier above 7FF";
        }
        e->kind = ENTRY_DATA;
    } else if (id_digits == 8u) {
        if (id & ERROR_FLAG) {
            e->kind = ENTRY_ERROR;
            id &= ~ERROR_FLAG;
        } else if (id > EXTENDED_MAX) {
            return "29-bit identifier above 1FFFFFFF";
        } else {
            e->kind = ENTRY_EXTENDED;
        }
    } else {
        return "identifier must have 3 (11-bit) or 8 (29-bit) hex digits";
    }
    e->frame.id = id;

    const char *data = hash + 1;
    size_t count = 0;
    if (data < frame_end && *data == '#') {
        uint8_t fd[64];
        if (data + 1 >= frame_end || number_text_hex_digit(data[1]) < 0) {
            return "CAN FD frame must be ID##FLAGS DATA";
        }
        const char *why = parse_data(data + 2, frame_end, fd, sizeof fd, &count);
        if (why != NULL) {
            return why;
        }
        e->kind = e->kind == ENTRY_ERROR ? ENTRY_ERROR : ENTRY_FD;
        return e->kind == ENTRY_ERROR ? "error frame written as CAN FD" : NULL;
    }
    if (data < frame_end && (*data == 'R' || *data == 'r')) {
        if (e->kind == ENTRY_ERROR) {
            return "error frame written as a remote frame";
        }
        ptrdiff_t length = frame_end - data;
        if (length > 2 || (length == 2 && (data[1] < '0' || data[1] > '8'))) {
            return "remote frame must be ID#R or ID#R0..8";
        }
        e->kind = ENTRY_REMOTE;
        return NULL;
    }
    const char *why = parse_data(data, frame_end, e->frame.data, HAL_CAN_MAX_DLC, &count);
    if (why != NULL) {
        return why;
    }
    e->frame.dlc = (uint8_t)count;
    return NULL;
}

static void fail(host_can_log_t *log, const char *format_prefix, const char *why)
{
    if (!log->failed) {
        log->failed = true;
        (void)snprintf(log->message, sizeof log->message, "%s:%lu: %s%s", log->in_name, log->line,
                       format_prefix, why);
    }
}

/* One line into text, terminated, its line end dropped: true, or false at the end of the
 * log or on an error (log->failed). Byte by byte rather than fgets: fgets cannot tell a
 * NUL from the end of what it read, so a NUL would cut a line short unseen and leave the
 * rest of it to be read as a line of its own. */
static bool read_text_line(host_can_log_t *log, char text[LINE_MAX_BYTES])
{
    size_t length = 0;
    int c;
    while ((c = getc(log->in)) != EOF && c != '\n') {
        if (c == '\0') {
            char why[64];
            log->line++;
            (void)snprintf(why, sizeof why, "NUL byte (byte %lu of the line): not a text file",
                           (unsigned long)length + 1u);
            fail(log, "", why);
            return false;
        }
        if (length == LINE_MAX_BYTES - 2u) {
            log->line++;
            fail(log, "", "line too long for a candump -L log");
            return false;
        }
        text[length++] = (char)c;
    }
    if (c == EOF) {
        if (ferror(log->in)) {
            fail(log, "read error: ", strerror(errno));
            return false;
        }
        if (length == 0) {
            return false;
        }
    }
    log->line++;
    while (length > 0 && text[length - 1u] == '\r') {
        length--;
    }
    text[length] = '\0';
    return true;
}

/* The next frame line into *e: true, or false at the end or on an error (log->failed). */
static bool read_entry(host_can_log_t *log, entry_t *e)
{
    char text[LINE_MAX_BYTES];
    while (!log->failed && read_text_line(log, text)) {
        /* As canplayer: a line not starting with '(' is a comment. */
        if (text[0] != '(') {
            continue;
        }
        const char *why = parse_line(text, e);
        if (why != NULL) {
            fail(log, "not a candump -L line: ", why);
            return false;
        }
        if (log->have_previous && e->log_us < log->previous_log_us) {
            fail(log, "", "timestamp before the previous line's");
            return false;
        }
        log->have_previous = true;
        log->previous_log_us = e->log_us;
        return true;
    }
    return false;
}

static bool is_pose(const entry_t *e)
{
    return e->kind == ENTRY_DATA && hand_pose_link_handles(e->frame.id);
}

host_can_log_t *host_can_log_open(const char *input_path, uint64_t first_time_us,
                                  char error[HOST_ERROR_MAX])
{
    host_can_log_t *log = calloc(1, sizeof *log);
    if (log == NULL) {
        (void)snprintf(error, HOST_ERROR_MAX, "out of memory");
        return NULL;
    }
    (void)sim_text_escape_string(log->in_name, sizeof log->in_name, input_path);
    (void)snprintf(log->out_iface, sizeof log->out_iface, "vcan0");
    log->in = fopen(input_path, "r");
    if (log->in == NULL) {
        (void)snprintf(error, HOST_ERROR_MAX, "%s: %s", log->in_name, strerror(errno));
        free(log);
        return NULL;
    }
    entry_t e;
    bool have_first = false;
    int64_t reference = 0;
    while (read_entry(log, &e)) {
        if (!have_first) {
            have_first = true;
            reference = e.log_us;
            (void)snprintf(log->out_iface, sizeof log->out_iface, "%s", e.iface);
        }
        if (is_pose(&e)) {
            reference = e.log_us;
            break;
        }
    }
    if (log->failed) {
        (void)snprintf(error, HOST_ERROR_MAX, "%s", log->message);
        host_can_log_close(log);
        return NULL;
    }
    if (fseek(log->in, 0L, SEEK_SET) != 0) {
        (void)snprintf(error, HOST_ERROR_MAX,
                       "%s: cannot read it twice (%s): a file, not a "
                       "pipe, please",
                       log->in_name, strerror(errno));
        host_can_log_close(log);
        return NULL;
    }
    log->line = 0;
    log->have_previous = false;
    log->offset_us = (int64_t)first_time_us - reference;
    (void)sim_text_escape_string(log->out_iface_text, sizeof log->out_iface_text, log->out_iface);
    return log;
}

void host_can_log_set_output(host_can_log_t *log, FILE *out)
{
    log->out = out;
}

void host_can_log_close(host_can_log_t *log)
{
    if (log != NULL) {
        if (log->in != NULL) {
            (void)fclose(log->in);
        }
        free(log);
    }
}

bool host_can_log_failed(const host_can_log_t *log, const char **message)
{
    *message = log->message;
    return log->failed;
}

const char *host_can_log_interface(const host_can_log_t *log)
{
    return log->out_iface;
}

int host_can_log_input_fd(const host_can_log_t *log)
{
    return fileno(log->in);
}

int host_can_log_write_error(const host_can_log_t *log)
{
    return log->out_errno;
}

size_t host_can_log_format(char *line, uint64_t time_us, const char *iface,
                           const hal_can_frame_t *frame)
{
    static const char hex[] = "0123456789ABCDEF";
    int n = snprintf(line, HOST_CAN_LOG_LINE_MAX, "(%" PRIu64 ".%06" PRIu64 ") %.*s %03" PRIX32 "#",
                     time_us / 1000000u, time_us % 1000000u, (int)(HOST_CAN_IFACE_TEXT_MAX - 1u),
                     iface, frame->id);
    size_t used = n < 0 ? 0u : (size_t)n;
    for (uint8_t i = 0; i < frame->dlc && i < HAL_CAN_MAX_DLC && used + 3u <= HOST_CAN_LOG_LINE_MAX;
         i++) {
        line[used++] = hex[frame->data[i] >> 4];
        line[used++] = hex[frame->data[i] & 0x0fu];
    }
    line[used] = '\0';
    return used;
}

/* ---------------------------------------------------------------------------------------
 * The backend */

static bool load_next(host_can_log_t *log)
{
    if (!log->have_next && !log->eof && !log->failed) {
        log->have_next = read_entry(log, &log->next);
        log->eof = !log->have_next;
    }
    return log->have_next;
}

static hal_status_t log_start(void *context, const hal_can_filter_t *filters, uint32_t count)
{
    (void)context;
    (void)filters;
    (void)count;
    return HAL_OK;
}

static bool log_input_waiting(void *context, int64_t until_us)
{
    host_can_log_t *log = context;
    return load_next(log) && log->next.log_us + log->offset_us <= until_us;
}

static bool log_receive(void *context, hal_can_frame_t *frame)
{
    host_can_log_t *log = context;
    host_can_counts_t *counts = host_can_counts();
    int64_t horizon = host_sampling_horizon_us();
    while (load_next(log) && log->next.log_us + log->offset_us <= horizon) {
        entry_t *e = &log->next;
        log->have_next = false;
        if (e->kind == ENTRY_ERROR) {
            host_can_error_frame(e->frame.id, e->frame.data);
        } else if (e->kind == ENTRY_DATA && host_can_accepts(e->frame.id)) {
            *frame = e->frame;
            return true;
        } else {
            /* What the controller's filters (standard data frames only) would keep out. */
            counts->filtered++;
        }
    }
    return false;
}

static hal_status_t log_transmit(void *context, const hal_can_frame_t *frame)
{
    host_can_log_t *log = context;
    if (log->out == NULL) {
        return HAL_ERROR_HARDWARE;
    }
    char line[HOST_CAN_LOG_LINE_MAX + 1u];
    size_t length = host_can_log_format(line, hal_time_us(), log->out_iface_text, frame);
    line[length++] = '\n';
    /* The stream's error flag keeps that a write failed, for the caller's check at the end;
     * errno says why, and is kept here for its message. */
    if (fwrite(line, 1, length, log->out) != length) {
        if (log->out_errno == 0) {
            log->out_errno = errno != 0 ? errno : EIO;
        }
        return HAL_ERROR_HARDWARE;
    }
    return HAL_OK;
}

const host_can_backend_t host_can_log_backend = {
    .start = log_start,
    .transmit = log_transmit,
    .receive = log_receive,
    .input_waiting = log_input_waiting,
    .wait = NULL,
};
