/* Painted-stack measurement: see stack_paint.h. */
#include "stack_paint.h"

/* From the linker script; only their addresses matter. */
extern uint32_t __stack_start[];
extern uint32_t __stack_end[];

/* Written so that it needs no stack frame of its own (a leaf using only scratch registers),
 * so its stack pointer is the caller's. */
uintptr_t stack_paint(void)
{
    uintptr_t sp;
    __asm__ volatile("mov %0, sp" : "=r"(sp));
    for (volatile uint32_t *p = __stack_start; (uintptr_t)p < sp; p++) {
        *p = STACK_PAINT_PATTERN;
    }
    return sp;
}

static const uint32_t *lowest_used(void)
{
    const uint32_t *p = __stack_start;
    while (p < __stack_end && *p == STACK_PAINT_PATTERN) {
        p++;
    }
    return p;
}

uint32_t stack_used_below(uintptr_t top)
{
    uintptr_t lowest = (uintptr_t)lowest_used();
    return lowest < top ? (uint32_t)(top - lowest) : 0u;
}

uint32_t stack_high_water_bytes(void)
{
    return (uint32_t)((uintptr_t)__stack_end - (uintptr_t)lowest_used());
}

uint32_t stack_size_bytes(void)
{
    return (uint32_t)((uintptr_t)__stack_end - (uintptr_t)__stack_start);
}

uint32_t stack_current_bytes(void)
{
    uintptr_t sp;
    __asm__ volatile("mov %0, sp" : "=r"(sp));
    return (uint32_t)((uintptr_t)__stack_end - sp);
}
