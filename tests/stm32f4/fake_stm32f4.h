/* Fake STM32F4 peripherals for host tests of hal/stm32f4/: force-included (-include) into
 * the drivers and their tests, before stm32f4_regs.h.
 *
 * Every base address the register header lets a build redefine points into one RAM block,
 * fake_regs, and so does the configuration flash. Plain RAM only remembers what was
 * written; the hardware's reactions that a driver waits for happen in stm32f4_poll_hook
 * (stm32f4_cpu.h), which the drivers call in every bounded wait: ready flags follow their
 * enables, the flash erases and programs (only clearing bits, as flash does), bxCAN enters
 * and leaves init mode and releases FIFO output mailboxes, the IWDG finishes its updates.
 * Each reaction can be disabled to test a timeout. Interrupt handlers are driven by hand. */
#ifndef ARMPOSE_FAKE_STM32F4_H
#define ARMPOSE_FAKE_STM32F4_H

#include <stdbool.h>
#include <stdint.h>

#define STM32F4_FAKE_CPU 1

#define STM32F4_SCB_BASE ((uintptr_t)&fake_regs.scb)
#define STM32F4_CPACR_ADDR ((uintptr_t)&fake_regs.cpacr)
#define STM32F4_SYSTICK_BASE ((uintptr_t)&fake_regs.systick)
#define STM32F4_RCC_BASE ((uintptr_t)&fake_regs.rcc)
#define STM32F4_FLASH_IF_BASE ((uintptr_t)&fake_regs.flash_if)
#define STM32F4_PWR_BASE ((uintptr_t)&fake_regs.pwr)
#define STM32F4_GPIOA_BASE ((uintptr_t)fake_regs.gpio)
#define STM32F4_TIM2_BASE ((uintptr_t)&fake_regs.tim2)
#define STM32F4_TIM5_BASE ((uintptr_t)&fake_regs.tim5)
#define STM32F4_ADC1_BASE ((uintptr_t)&fake_regs.adc1)
#define STM32F4_ADC_COMMON_BASE ((uintptr_t)&fake_regs.adc_common)
#define STM32F4_DMA2_BASE ((uintptr_t)&fake_regs.dma2)
#define STM32F4_CAN1_BASE ((uintptr_t)&fake_regs.can1)
#define STM32F4_IWDG_BASE ((uintptr_t)&fake_regs.iwdg)
#define STM32F4_DBGMCU_BASE ((uintptr_t)&fake_regs.dbgmcu)
#define STM32F4_NVIC_BASE ((uintptr_t)&fake_regs.nvic)
#define STM32F4_CONFIG_BASE ((uintptr_t)fake_regs.config_flash)

#include "stm32f4_regs.h"

#define FAKE_GPIO_PORTS 3u /* A-C, 0x400 bytes apart */
#define FAKE_CONFIG_WORDS (2u * STM32F4_CONFIG_SLOT_SIZE / 4u)

typedef struct {
    stm32f4_scb_t scb;
    uint32_t cpacr;
    stm32f4_systick_t systick;
    stm32f4_rcc_t rcc;
    stm32f4_flash_if_t flash_if;
    stm32f4_pwr_t pwr;
    uint32_t gpio[FAKE_GPIO_PORTS][0x400u / 4u];
    stm32f4_tim_t tim2;
    stm32f4_tim_t tim5;
    stm32f4_adc_t adc1;
    stm32f4_adc_common_t adc_common;
    stm32f4_dma_t dma2;
    stm32f4_can_t can1;
    stm32f4_iwdg_t iwdg;
    stm32f4_dbgmcu_t dbgmcu;
    stm32f4_nvic_t nvic;
    uint32_t config_flash[FAKE_CONFIG_WORDS];
} fake_regs_t;

extern fake_regs_t fake_regs;

#define FAKE_CAN_FIFO_DEPTH 3u

typedef struct {
    uint32_t rir, rdtr, rdlr, rdhr;
} fake_can_frame_t;

typedef struct {
    /* Reactions switched off: the flag a driver waits for never comes. */
    bool hse_dead;
    bool pll_dead;
    bool switch_dead;
    bool can_mode_stuck;
    bool iwdg_stuck;
    /* Flash: error flags the next operation ends with; bits of one word that stay 0. */
    uint32_t flash_error;
    uint32_t flash_stuck_word; /* index into config_flash */
    uint32_t flash_stuck_zero_bits;
    /* Observations. */
    uint32_t polls;
    uint32_t wfe_calls;
    uint32_t erases[16]; /* per sector number */
    uint32_t words_programmed;
    uint32_t flash_bad_writes; /* changed without PG and PSIZE x32 */
    bool irq_masked;
    /* bxCAN receive FIFO 0 as the controller holds it. */
    fake_can_frame_t can_fifo[FAKE_CAN_FIFO_DEPTH];
    uint32_t can_fifo_count;
    uint32_t can_rx_flags; /* FULL, FOVR as the controller set them */
} fake_state_t;

extern fake_state_t fake;

/* Every register at its reset value (those the drivers depend on), flash erased, the
 * state above cleared and every reaction working. */
void fake_stm32f4_reset(void);
/* The whole configuration flash holding `value`, as if programmed so long ago. */
void fake_flash_fill(uint8_t value);
/* The host pointer a driver handed to the DMA as a 32-bit bus address. */
volatile void *fake_stm32f4_pointer(uint32_t bus_address);
/* A frame arriving on the bus into FIFO 0: dropped (FOVR) when the FIFO is full, as with
 * RFLM. */
void fake_can_receive(uint32_t rir, uint32_t rdtr, uint32_t rdlr, uint32_t rdhr);
/* After a FIFO 0 interrupt handler ran: the FULL/FOVR bits the handler wrote are cleared,
 * as write-1-to-clear bits are; RF0R shows the FIFO again. */
void fake_can_settle(void);

#endif
