/* Core-level helpers the STM32F4 drivers share: interrupt masking, sleep, bounded waits,
 * NVIC lines, the bus address a DMA controller is given.
 *
 * A host test build defines STM32F4_FAKE_CPU and provides these as functions of its own
 * (tests/stm32f4/): the masking and sleep instructions do not exist there, pointers are
 * 64 bits wide, and stm32f4_poll_hook lets the fake registers respond to what a driver
 * waits for. On the target the hook is empty and the rest are single instructions. */
#ifndef ARMPOSE_STM32F4_CPU_H
#define ARMPOSE_STM32F4_CPU_H

#include <stdbool.h>
#include <stdint.h>

#include "stm32f4_regs.h"

#ifdef STM32F4_FAKE_CPU

uint32_t stm32f4_irq_save(void);
void stm32f4_irq_restore(uint32_t saved);
void stm32f4_wfe(void);
void stm32f4_poll_hook(void);
uint32_t stm32f4_bus_address(const volatile void *pointer);
/* The set and clear registers are write-1 registers that RAM cannot imitate. */
void stm32f4_nvic_enable(uint32_t irq, uint32_t priority);
void stm32f4_nvic_disable(uint32_t irq);

#else

/* PRIMASK is saved rather than cleared on exit so that a section nested in an interrupt
 * handler or in another section does not unmask early. */
static inline uint32_t stm32f4_irq_save(void)
{
    uint32_t primask;
    __asm__ volatile("mrs %0, primask\n"
                     "cpsid i\n"
                     : "=r"(primask)::"memory");
    return primask;
}

static inline void stm32f4_irq_restore(uint32_t saved)
{
    __asm__ volatile("msr primask, %0" ::"r"(saved) : "memory");
}

/* Sleep until an event. Taking an interrupt sets the event register (ARMv7-M B1.5.18), so
 * an interrupt that came after the caller last looked for work makes this return at once,
 * where WFI would sleep through to the next one. */
static inline void stm32f4_wfe(void)
{
    __asm__ volatile("dsb\n"
                     "wfe\n" ::
                         : "memory");
}

static inline void stm32f4_poll_hook(void)
{
}

static inline uint32_t stm32f4_bus_address(const volatile void *pointer)
{
    return (uint32_t)(uintptr_t)pointer;
}

/* priority: 0 (most urgent) .. 15, in the implemented top bits of the byte. */
static inline void stm32f4_nvic_enable(uint32_t irq, uint32_t priority)
{
    STM32F4_NVIC->IPR[irq] = (uint8_t)((priority << (8u - STM32F4_NVIC_PRIO_BITS)) & 0xFFu);
    STM32F4_NVIC->ICPR[irq / 32u] = 1u << (irq % 32u);
    STM32F4_NVIC->ISER[irq / 32u] = 1u << (irq % 32u);
}

static inline void stm32f4_nvic_disable(uint32_t irq)
{
    STM32F4_NVIC->ICER[irq / 32u] = 1u << (irq % 32u);
}

#endif

/* Polls until (*reg & mask) == expected, at most `polls` times: false on timeout. The hook
 * comes before each look so that a fake can react to the write that started the wait. */
static inline bool stm32f4_wait_bits(STM32F4_REG *reg, uint32_t mask, uint32_t expected,
                                     uint32_t polls)
{
    for (uint32_t i = 0; i < polls; i++) {
        stm32f4_poll_hook();
        if ((*reg & mask) == expected) {
            return true;
        }
    }
    return false;
}

#endif
