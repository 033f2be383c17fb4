/* Escaped, bounded text: see sim_text.h. */
#include "sim_text.h"

#include <string.h>

#define CUT_MARK "..."
#define CUT_MARK_LENGTH 3u

static size_t escaped_length(unsigned char c)
{
    if (c == '\\') {
        return 2u;
    }
    return c >= 0x20 && c < 0x7f ? 1u : 4u;
}

static size_t put_escaped(char *out, unsigned char c)
{
    static const char hex[] = "0123456789abcdef";
    if (c == '\\') {
        out[0] = '\\';
        out[1] = '\\';
        return 2u;
    }
    if (c >= 0x20 && c < 0x7f) {
        out[0] = (char)c;
        return 1u;
    }
    out[0] = '\\';
    out[1] = 'x';
    out[2] = hex[c >> 4];
    out[3] = hex[c & 0x0fu];
    return 4u;
}

const char *sim_text_escape(char *out, size_t out_size, const char *text, size_t length)
{
    size_t total = 0;
    size_t used = 0;
    size_t i;
    size_t room;

    if (out == NULL || out_size < SIM_TEXT_MIN) {
        return out;
    }
    /* Whether all of it fits decides whether room must be kept for the cut mark. */
    for (i = 0; i < length && total < out_size; i++) {
        total += escaped_length((unsigned char)text[i]);
    }
    room = total < out_size ? out_size - 1u : out_size - 1u - CUT_MARK_LENGTH;
    for (i = 0; i < length; i++) {
        unsigned char c = (unsigned char)text[i];
        if (used + escaped_length(c) > room) {
            break;
        }
        used += put_escaped(out + used, c);
    }
    if (i < length) {
        memcpy(out + used, CUT_MARK, CUT_MARK_LENGTH);
        used += CUT_MARK_LENGTH;
    }
    out[used] = '\0';
    return out;
}

const char *sim_text_escape_string(char *out, size_t out_size, const char *text)
{
    if (text == NULL) {
        text = "(null)";
    }
    return sim_text_escape(out, out_size, text, strlen(text));
}

static const char *escaped_in_turn(const char *text, size_t length, size_t size)
{
    static char buffers[4][SIM_TEXT_PATH];
    static unsigned next;
    char *out = buffers[next++ % 4u];
    return sim_text_escape(out, size < SIM_TEXT_PATH ? size : SIM_TEXT_PATH, text, length);
}

const char *sim_text_path(const char *path)
{
    return escaped_in_turn(path, strlen(path), SIM_TEXT_PATH);
}

const char *sim_text_item(const char *text)
{
    return escaped_in_turn(text, strlen(text), SIM_TEXT_SHORT);
}
