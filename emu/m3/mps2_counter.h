/* Instruction counter of the emulated Cortex-M3 (QEMU 7.2's mps2-an385, the Cortex-M3 of
 * ARM's MPS2 board; included by emu/emu_counter.h with EMU_MACHINE_MPS2).
 *
 * Under `-icount shift=0` every instruction advances QEMU's virtual clock by 1 ns. The board
 * model clocks its CPU and peripherals at 25 MHz, so its CMSDK APB timer 0 (0x40000000, a
 * 32-bit down counter) counts once per 40 instructions: a count resolves 40 instructions,
 * and a 20 s session (~3e8 instructions) is far from the 2^32 counts (1.7e11 instructions)
 * of a wrap. Differences of emu_counter_read are exact to +-40 per reading pair; means over
 * thousands of steps are exact to well under one instruction, since the reading phase
 * varies from step to step. emu_replay.c's counter check (EMU_COUNTER_TOLERANCE) verifies the
 * rate against a loop of known length before any figure is reported. SysTick, also at
 * 25 MHz here, is what the check compares against as well. */
#ifndef ARMPOSE_MPS2_COUNTER_H
#define ARMPOSE_MPS2_COUNTER_H

#include <stdint.h>

#include "stm32f4_regs.h" /* the SysTick of every ARMv7-M core */

#define MPS2_INSTRUCTIONS_PER_COUNT 40u

#define MPS2_TIMER0_BASE 0x40000000u
#define MPS2_TIMER0_CTRL (*(volatile uint32_t *)(MPS2_TIMER0_BASE + 0x00u))
#define MPS2_TIMER0_VALUE (*(volatile uint32_t *)(MPS2_TIMER0_BASE + 0x04u))
#define MPS2_TIMER0_RELOAD (*(volatile uint32_t *)(MPS2_TIMER0_BASE + 0x08u))
#define MPS2_TIMER_CTRL_ENABLE 1u

static inline void emu_counter_start(void)
{
    MPS2_TIMER0_CTRL = 0u;
    MPS2_TIMER0_RELOAD = 0xFFFFFFFFu;
    MPS2_TIMER0_VALUE = 0xFFFFFFFFu;
    MPS2_TIMER0_CTRL = MPS2_TIMER_CTRL_ENABLE;
    STM32F4_SYSTICK->LOAD = STM32F4_SYSTICK_MAX;
    STM32F4_SYSTICK->VAL = 0u;
    STM32F4_SYSTICK->CTRL = STM32F4_SYSTICK_CTRL_ENABLE | STM32F4_SYSTICK_CTRL_CLKSOURCE;
}

/* Instructions executed so far (mod 2^32), to MPS2_INSTRUCTIONS_PER_COUNT. Products of
 * counts wrap consistently, so differences stay right. */
static inline uint32_t emu_counter_read(void)
{
    return (0xFFFFFFFFu - MPS2_TIMER0_VALUE) * MPS2_INSTRUCTIONS_PER_COUNT;
}

static inline uint32_t emu_systick_read(void)
{
    return STM32F4_SYSTICK->VAL;
}

#endif
