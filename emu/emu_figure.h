/* The `name: value unit` lines the emulated benchmarks and harnesses print on semihosting's
 * standard output (emu_calibration_bench.c, emu_board_calibration.c), and the read callback
 * their session readers take. No stdio: newlib's would grow every image. */
#ifndef ARMPOSE_EMU_FIGURE_H
#define ARMPOSE_EMU_FIGURE_H

#include <stdint.h>

/* "name: value unit\n", value in decimal with its sign. */
void emu_figure(const char *name, int64_t value, const char *unit);

/* emu_read_fn (emu_session.h) over a semihosting handle: context points to the int32_t. */
int32_t emu_read_semihosting(void *context, char *buffer, uint32_t size);

#endif
