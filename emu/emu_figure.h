/* The `name: value unit` lines the emulated benchmarks and harnesses print on semihosting's
 * standard output (the replay program's --bench and --calibrate, emu_calibration_bench.c,
 * emu_board_calibration.c), and their session reader over a semihosting handle. No stdio:
 * newlib's would grow every image. */
#ifndef ARMPOSE_EMU_FIGURE_H
#define ARMPOSE_EMU_FIGURE_H

#include <stdint.h>

#include "session_stream.h"

/* The session reader's buffer on the targets: their RAM is small, so a line longer than
 * this passes through it in pieces (replay/session_stream.h). */
#define EMU_SESSION_BUFFER 512u

/* Figure names start with the core and build they measure (mk/m3.mk names its own). */
#ifndef EMU_FIGURE_PREFIX
#define EMU_FIGURE_PREFIX "m4f_"
#endif

/* "name: value unit\n", value in decimal with its sign. */
void emu_figure(const char *name, int64_t value, const char *unit);

/* session_stream_open on the semihosting file *handle, with this file's buffer of
 * EMU_SESSION_BUFFER bytes: one session at a time. `path` names it in messages. */
session_status_t emu_open_session(session_stream_t *session, int32_t *handle, const char *path,
                                  session_mode_t mode);

#endif
