/* The files armpose-sim writes (the posture CSV, --can-out's log, --calibrate's file). A
 * regular file, or a new one, is written to a temporary file beside it and renamed into
 * place only on success, so that a failed run leaves the old file as it was; a fatal
 * signal removes the temporary file. Anything else that exists (a device such as
 * /dev/null, a FIFO, a terminal) is written directly, as is standard output ('-'): a
 * rename would replace the device node or the FIFO by a regular file, and as root that is
 * /dev/null gone for every program. A symbolic link is followed: to a regular file, that
 * file is replaced and the link kept (/dev/stdout redirected to a file is such a link, in
 * /dev); to anything else, it is written directly. Messages go to standard error. */
#ifndef ARMPOSE_SIM_OUTPUT_H
#define ARMPOSE_SIM_OUTPUT_H

#include <stdbool.h>
#include <stddef.h>
#include <stdio.h>

typedef enum {
    SIM_OUTPUT_STDOUT = 0,
    SIM_OUTPUT_DIRECT,
    SIM_OUTPUT_REPLACE
} sim_output_kind_t;

typedef struct {
    const char *path; /* as given */
    char *target;     /* SIM_OUTPUT_REPLACE through a symbolic link: the file */
    sim_output_kind_t kind;
    FILE *file; /* NULL: not open */
} sim_output_t;

/* An output not opened: sim_output_close does nothing with it. */
#define SIM_OUTPUT_NONE                     \
    {                                       \
        NULL, NULL, SIM_OUTPUT_STDOUT, NULL \
    }

/* Opens the output for path ('-': standard output): true, or false with the message
 * printed. Only one replaced file may be open at a time (the signal handler's). */
bool sim_output_open(sim_output_t *out, const char *path);
/* The output's name in messages, escaped (sim_text_path). */
const char *sim_output_name(const sim_output_t *out);
/* Completes the output: flushed and closed, a replacement renamed into place only when
 * ok and everything succeeded (and removed otherwise). write_errno: the errno of a write
 * that failed earlier, when the writer kept it (0: take what the flush says). A write
 * error is reported when ok; returns ok and whether the output is complete. */
bool sim_output_close(sim_output_t *out, bool ok, int write_errno);

/* Whether the output path ('-': standard output) is, as it is now, the same file as the
 * open input fd: by device and inode, so that another name, a hard link or a symbolic link
 * is found too. A terminal or /dev/null may well be both, and a socket (inetd) is: those
 * are not overwritten by writing. */
bool sim_output_is_input(const char *path, int fd);

/* handler for each of signals[0, count), without SA_RESTART, so that a poll waiting
 * returns at once: the output's cleanup on a fatal signal, and the live mode's stop. */
void sim_catch_signals(const int *signals, size_t count, void (*handler)(int));

#endif
