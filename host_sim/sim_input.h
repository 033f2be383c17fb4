/* What the end of an input file means. A regular file's end is its end: a last line without
 * a newline is the file's last line. A pipe, FIFO, socket or terminal ends when its writers
 * close (a terminal at Ctrl-D), and a writer that stopped mid-line (a killed producer, a
 * second writer that never came) looks the same, so a stream's last line counts only with
 * its newline: otherwise the value cut in half would be read as a shorter, plausible
 * number. */
#ifndef ARMPOSE_SIM_INPUT_H
#define ARMPOSE_SIM_INPUT_H

#include <stdbool.h>
#include <stdio.h>

/* True for an input whose end may be a writer that stopped; false for a regular file and
 * for a stream without a descriptor (a memory buffer). */
bool sim_input_is_stream(FILE *file);

#endif
