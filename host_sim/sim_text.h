/* Text that armpose-sim prints but did not write itself: file names, option values, the
 * interface names and other bytes of its input files. Any of them may hold control
 * characters (an ESC sequence recolours or clears a terminal, a CR overwrites the line
 * before it) or be arbitrarily long, so they are printed escaped and bounded: printable
 * ASCII stays as it is, a backslash becomes \\ and every other byte \xHH, and what does
 * not fit the buffer is cut, "..." saying so. The result is printable ASCII without
 * spaces added, so it can stand for a candump interface name too. */
#ifndef ARMPOSE_SIM_TEXT_H
#define ARMPOSE_SIM_TEXT_H

#include <stddef.h>

/* Buffer sizes: for a short item (an option's value, an unknown option's name), enough
 * to recognise it; for a path, enough for any sensible one. */
#define SIM_TEXT_SHORT 72u
#define SIM_TEXT_PATH 1024u
/* Smallest buffer the functions accept: room for one escaped byte and the "...". */
#define SIM_TEXT_MIN 8u

/* text[0, length) escaped into out (out_size >= SIM_TEXT_MIN bytes, always terminated).
 * Returns out. */
const char *sim_text_escape(char *out, size_t out_size, const char *text, size_t length);
/* The same for a terminated string; NULL is shown as "(null)". */
const char *sim_text_escape_string(char *out, size_t out_size, const char *text);

/* For messages: a path (bounded to SIM_TEXT_PATH) or a short item such as an option's
 * value (SIM_TEXT_SHORT) escaped into one of four static buffers, used in turn, so that
 * one message can show up to four of them. Not reentrant. */
const char *sim_text_path(const char *path);
const char *sim_text_item(const char *text);

#endif
