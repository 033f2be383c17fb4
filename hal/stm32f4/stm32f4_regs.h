/* STM32F405 / Cortex-M4F registers: only what this project uses, written from the
 * reference manual (RM0090) and the ARMv7-M Architecture Reference Manual.
 *
 * Every block is a struct laid over its base address. The base addresses are macros that a
 * host test build may redefine before including this header (point them at a RAM block to
 * exercise a driver against fake registers). */
#ifndef ARMPOSE_STM32F4_REGS_H
#define ARMPOSE_STM32F4_REGS_H

#include <stdint.h>

#define STM32F4_REG volatile uint32_t

/* ---------------------------------------------------------------------------------------
 * Memory map (RM0090 section 2.3) */

#define STM32F4_FLASH_BASE 0x08000000u   /* 1 MiB main flash, sectors 0-11 */
#define STM32F4_FLASH_SIZE 0x00100000u
#define STM32F4_SRAM_BASE 0x20000000u    /* SRAM1 112 KiB + SRAM2 16 KiB, contiguous */
#define STM32F4_SRAM_SIZE 0x00020000u
#define STM32F4_CCM_BASE 0x10000000u     /* 64 KiB core-coupled data RAM (no DMA access) */
#define STM32F4_CCM_SIZE 0x00010000u

/* ---------------------------------------------------------------------------------------
 * System control block (ARMv7-M B3.2) */

#ifndef STM32F4_SCB_BASE
#define STM32F4_SCB_BASE 0xE000ED00u
#endif
#ifndef STM32F4_CPACR_ADDR
#define STM32F4_CPACR_ADDR 0xE000ED88u
#endif

typedef struct {
    STM32F4_REG CPUID;           /* 0x00 */
    STM32F4_REG ICSR;            /* 0x04 */
    STM32F4_REG VTOR;            /* 0x08 */
    STM32F4_REG AIRCR;           /* 0x0C */
    STM32F4_REG SCR;             /* 0x10 */
    STM32F4_REG CCR;             /* 0x14 */
    STM32F4_REG SHPR[3];         /* 0x18 */
    STM32F4_REG SHCSR;           /* 0x24 */
    STM32F4_REG CFSR;            /* 0x28 MMFSR | BFSR << 8 | UFSR << 16 */
    STM32F4_REG HFSR;            /* 0x2C */
    STM32F4_REG DFSR;            /* 0x30 */
    STM32F4_REG MMFAR;           /* 0x34 */
    STM32F4_REG BFAR;            /* 0x38 */
    STM32F4_REG AFSR;            /* 0x3C */
} stm32f4_scb_t;

#define STM32F4_SCB ((stm32f4_scb_t *)STM32F4_SCB_BASE)
/* Coprocessor access control: CP10 and CP11 (the FPU) are bits 20-23. */
#define STM32F4_CPACR (*(STM32F4_REG *)STM32F4_CPACR_ADDR)
#define STM32F4_CPACR_CP10_CP11_FULL (0xFu << 20)

#define STM32F4_AIRCR_VECTKEY (0x05FAu << 16)
#define STM32F4_AIRCR_SYSRESETREQ (1u << 2)
#define STM32F4_CCR_DIV_0_TRP (1u << 4)   /* trap integer division by zero */
#define STM32F4_SHCSR_MEMFAULTENA (1u << 16)
#define STM32F4_SHCSR_BUSFAULTENA (1u << 17)
#define STM32F4_SHCSR_USGFAULTENA (1u << 18)

/* ---------------------------------------------------------------------------------------
 * SysTick (ARMv7-M B3.3): 24-bit down counter */

#ifndef STM32F4_SYSTICK_BASE
#define STM32F4_SYSTICK_BASE 0xE000E010u
#endif

typedef struct {
    STM32F4_REG CTRL;            /* 0x00 CSR */
    STM32F4_REG LOAD;            /* 0x04 RVR */
    STM32F4_REG VAL;             /* 0x08 CVR: any write clears it */
    STM32F4_REG CALIB;           /* 0x0C */
} stm32f4_systick_t;

#define STM32F4_SYSTICK ((stm32f4_systick_t *)STM32F4_SYSTICK_BASE)
#define STM32F4_SYSTICK_CTRL_ENABLE (1u << 0)
#define STM32F4_SYSTICK_CTRL_TICKINT (1u << 1)
#define STM32F4_SYSTICK_CTRL_CLKSOURCE (1u << 2)   /* 1: processor clock, 0: HCLK / 8 */
#define STM32F4_SYSTICK_CTRL_COUNTFLAG (1u << 16)
#define STM32F4_SYSTICK_MAX 0x00FFFFFFu

/* ---------------------------------------------------------------------------------------
 * Reset and clock control (RM0090 section 7.3) */

#ifndef STM32F4_RCC_BASE
#define STM32F4_RCC_BASE 0x40023800u
#endif

typedef struct {
    STM32F4_REG CR;              /* 0x00 */
    STM32F4_REG PLLCFGR;         /* 0x04 */
    STM32F4_REG CFGR;            /* 0x08 */
    STM32F4_REG CIR;             /* 0x0C */
    STM32F4_REG AHB1RSTR;        /* 0x10 */
    STM32F4_REG AHB2RSTR;        /* 0x14 */
    STM32F4_REG AHB3RSTR;        /* 0x18 */
    uint32_t reserved0;          /* 0x1C */
    STM32F4_REG APB1RSTR;        /* 0x20 */
    STM32F4_REG APB2RSTR;        /* 0x24 */
    uint32_t reserved1[2];       /* 0x28 */
    STM32F4_REG AHB1ENR;         /* 0x30 */
    STM32F4_REG AHB2ENR;         /* 0x34 */
    STM32F4_REG AHB3ENR;         /* 0x38 */
    uint32_t reserved2;          /* 0x3C */
    STM32F4_REG APB1ENR;         /* 0x40 */
    STM32F4_REG APB2ENR;         /* 0x44 */
    uint32_t reserved3[2];       /* 0x48 */
    STM32F4_REG AHB1LPENR;       /* 0x50 */
    STM32F4_REG AHB2LPENR;       /* 0x54 */
    STM32F4_REG AHB3LPENR;       /* 0x58 */
    uint32_t reserved4;          /* 0x5C */
    STM32F4_REG APB1LPENR;       /* 0x60 */
    STM32F4_REG APB2LPENR;       /* 0x64 */
    uint32_t reserved5[2];       /* 0x68 */
    STM32F4_REG BDCR;            /* 0x70 */
    STM32F4_REG CSR;             /* 0x74 */
    uint32_t reserved6[2];       /* 0x78 */
    STM32F4_REG SSCGR;           /* 0x80 */
    STM32F4_REG PLLI2SCFGR;      /* 0x84 */
} stm32f4_rcc_t;

#define STM32F4_RCC ((stm32f4_rcc_t *)STM32F4_RCC_BASE)
#define STM32F4_RCC_CR_HSION (1u << 0)
#define STM32F4_RCC_CR_HSIRDY (1u << 1)
#define STM32F4_RCC_CR_HSEON (1u << 16)
#define STM32F4_RCC_CR_HSERDY (1u << 17)
#define STM32F4_RCC_CR_PLLON (1u << 24)
#define STM32F4_RCC_CR_PLLRDY (1u << 25)
/* PLLCFGR fields: PLLM bits 0-5, PLLN 6-14, PLLP 16-17 ((P / 2) - 1), PLLSRC 22, PLLQ 24-27. */
#define STM32F4_RCC_PLLCFGR_PLLSRC_HSE (1u << 22)
/* CFGR: SW bits 0-1, SWS 2-3, HPRE 4-7, PPRE1 10-12, PPRE2 13-15. */
#define STM32F4_RCC_CFGR_SW_PLL 2u
#define STM32F4_RCC_CFGR_SWS_MASK (3u << 2)
#define STM32F4_RCC_CFGR_SWS_PLL (2u << 2)
#define STM32F4_RCC_AHB1ENR_GPIOAEN (1u << 0)   /* GPIOx: bit x - 'A' */
#define STM32F4_RCC_AHB1ENR_CRCEN (1u << 12)
#define STM32F4_RCC_AHB1ENR_CCMDATARAMEN (1u << 20)

/* ---------------------------------------------------------------------------------------
 * Flash interface (RM0090 section 3.9) */

#ifndef STM32F4_FLASH_IF_BASE
#define STM32F4_FLASH_IF_BASE 0x40023C00u
#endif

typedef struct {
    STM32F4_REG ACR;             /* 0x00 */
    STM32F4_REG KEYR;            /* 0x04 */
    STM32F4_REG OPTKEYR;         /* 0x08 */
    STM32F4_REG SR;              /* 0x0C */
    STM32F4_REG CR;              /* 0x10 */
    STM32F4_REG OPTCR;           /* 0x14 */
} stm32f4_flash_if_t;

#define STM32F4_FLASH_IF ((stm32f4_flash_if_t *)STM32F4_FLASH_IF_BASE)
#define STM32F4_FLASH_ACR_LATENCY_MASK 0x7u  /* wait states: 5 at 168 MHz, 2.7-3.6 V */
#define STM32F4_FLASH_ACR_PRFTEN (1u << 8)
#define STM32F4_FLASH_ACR_ICEN (1u << 9)
#define STM32F4_FLASH_ACR_DCEN (1u << 10)

/* ---------------------------------------------------------------------------------------
 * GPIO (RM0090 section 8.4): ports A-I, 0x400 apart */

#ifndef STM32F4_GPIOA_BASE
#define STM32F4_GPIOA_BASE 0x40020000u
#endif

typedef struct {
    STM32F4_REG MODER;           /* 0x00 2 bits per pin: 0 in, 1 out, 2 alternate, 3 analog */
    STM32F4_REG OTYPER;          /* 0x04 */
    STM32F4_REG OSPEEDR;         /* 0x08 */
    STM32F4_REG PUPDR;           /* 0x0C */
    STM32F4_REG IDR;             /* 0x10 */
    STM32F4_REG ODR;             /* 0x14 */
    STM32F4_REG BSRR;            /* 0x18 set bits 0-15, reset bits 16-31 */
    STM32F4_REG LCKR;            /* 0x1C */
    STM32F4_REG AFR[2];          /* 0x20 AFRL, 0x24 AFRH: 4 bits per pin */
} stm32f4_gpio_t;

#define STM32F4_GPIO(port_index) \
    ((stm32f4_gpio_t *)(STM32F4_GPIOA_BASE + 0x400u * (uint32_t)(port_index)))

/* Vector table: 16 system entries and 82 interrupt lines (RM0090 table 61, up to FPU = 81). */
#define STM32F4_IRQ_COUNT 82u
#define STM32F4_VECTOR_COUNT (16u + STM32F4_IRQ_COUNT)

#endif
