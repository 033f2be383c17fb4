/* Instruction counter of the emulated target.
 *
 * Under `-icount shift=0` QEMU advances its virtual clock by exactly 1 ns per executed
 * instruction, and a timer register read in the middle of a translation block sees the
 * exact count. What each timer counts then depends on its modelled clock, measured on QEMU
 * 7.2's netduinoplus2 with a loop of known length (armpose-emu --calibrate, emu/emu_replay.c):
 *   - SysTick runs from the 168 MHz SYSCLK: 0.168 ticks per instruction, so a reading
 *     resolves only about 6 instructions and needs scaling;
 *   - the general-purpose timers (TIM2-5) are modelled at a fixed 1 GHz whatever RCC says:
 *     TIM2 with prescaler 0 counts exactly one per instruction, on 32 bits.
 * So the benchmark counts with TIM2 (and emu_replay.c checks both rates at start, refusing to
 * report figures when they are off, e.g. when QEMU runs without -icount). None of this
 * holds on a real board, where the cycle counter DWT->CYCCNT would be used instead. */
#ifndef ARMPOSE_EMU_COUNTER_H
#define ARMPOSE_EMU_COUNTER_H

#ifdef EMU_MACHINE_MPS2
/* The Cortex-M3 images run on QEMU's mps2-an385, which has no TIM2. */
#include "mps2_counter.h"
#else

#include <stdint.h>

#include "stm32f4_regs.h"

#define EMU_TIM2_BASE 0x40000000u
#define EMU_TIM2_CR1 (*(volatile uint32_t *)(EMU_TIM2_BASE + 0x00u))
#define EMU_TIM2_EGR (*(volatile uint32_t *)(EMU_TIM2_BASE + 0x14u))
#define EMU_TIM2_CNT (*(volatile uint32_t *)(EMU_TIM2_BASE + 0x24u))
#define EMU_TIM2_PSC (*(volatile uint32_t *)(EMU_TIM2_BASE + 0x28u))
#define EMU_TIM2_ARR (*(volatile uint32_t *)(EMU_TIM2_BASE + 0x2Cu))

/* Free-running 32-bit TIM2 and SysTick (processor clock, full 24-bit reload). */
static inline void emu_counter_start(void)
{
    EMU_TIM2_PSC = 0u;
    EMU_TIM2_ARR = 0xFFFFFFFFu;
    EMU_TIM2_EGR = 1u; /* UG: load the prescaler, clear the counter */
    EMU_TIM2_CR1 = 1u; /* CEN */
    STM32F4_SYSTICK->LOAD = STM32F4_SYSTICK_MAX;
    STM32F4_SYSTICK->VAL = 0u;
    STM32F4_SYSTICK->CTRL = STM32F4_SYSTICK_CTRL_ENABLE | STM32F4_SYSTICK_CTRL_CLKSOURCE;
}

/* Instructions executed so far (mod 2^32). */
static inline uint32_t emu_counter_read(void)
{
    return EMU_TIM2_CNT;
}

static inline uint32_t emu_systick_read(void)
{
    return STM32F4_SYSTICK->VAL;
}

#endif /* EMU_MACHINE_MPS2 */

#endif
