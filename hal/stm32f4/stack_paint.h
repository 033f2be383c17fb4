/* Painted-stack measurement: the reset handler fills the unused stack with a pattern before
 * main runs; the high-water mark is the deepest word that no longer holds it.
 *
 * The stack is the linker script's .stack region [__stack_start, __stack_end) at the bottom
 * of SRAM: it grows down towards the start of SRAM, so an overflow runs into unmapped memory
 * and faults instead of silently overwriting .data or .bss. */
#ifndef ARMPOSE_STACK_PAINT_H
#define ARMPOSE_STACK_PAINT_H

#include <stdint.h>

#define STACK_PAINT_PATTERN 0xC5AC5AC5u

/* Fills the free stack (everything below the caller's stack pointer) with the pattern and
 * returns that stack pointer. The reset handler calls it once before main; calling it again
 * later re-arms the measurement below the caller, for stack_used_below. */
uintptr_t stack_paint(void);
/* Deepest use below `top` (a stack_paint return value) since that paint, in bytes. */
uint32_t stack_used_below(uintptr_t top);
/* Bytes of the stack ever used since the paint (a lower bound if a function reserved stack
 * it never wrote, which for a C program is a few words at most). */
uint32_t stack_high_water_bytes(void);
/* Bytes reserved for the stack by the linker script. */
uint32_t stack_size_bytes(void);
/* Bytes used right now (the caller's stack pointer). */
uint32_t stack_current_bytes(void);

#endif
