/* STM32F405 reset and exception entry (startup.c) and the hooks a platform provides.
 *
 * Reset: enable the FPU (CP10/CP11 full access) before any floating-point instruction, copy
 * .data from flash, zero .bss, paint the stack, stm32f4_platform_init(), main(), then
 * stm32f4_platform_exit() with main's return value. Every hook is weak: the emulated build
 * overrides exit and the fault report with semihosting; the board build keeps them and sets
 * up its clock tree from main (hal_board_init), where a failure can be reported. */
#ifndef ARMPOSE_STM32F4_STARTUP_H
#define ARMPOSE_STM32F4_STARTUP_H

#include <stdint.h>

/* The exception frame the core stacked on a fault: r0-r3, r12, lr, pc, xpsr. */
typedef struct {
    uint32_t r0, r1, r2, r3, r12, lr, pc, xpsr;
} stm32f4_exception_frame_t;

/* Clock tree and early hardware setup, after .data/.bss and before main. Default: nothing
 * (the core runs from the 16 MHz HSI). */
void stm32f4_platform_init(void);
/* Where main's return goes. Default: sleep forever. */
void stm32f4_platform_exit(int status);
/* HardFault, MemManage, BusFault, UsageFault, NMI and any unexpected interrupt land here
 * with the stacked frame and the active exception number (IPSR). Default: sleep forever. */
void stm32f4_fault(const stm32f4_exception_frame_t *frame, uint32_t exception);

int main(void);

#endif
