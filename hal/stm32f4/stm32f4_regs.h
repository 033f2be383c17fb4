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

#define STM32F4_FLASH_BASE 0x08000000u /* 1 MiB main flash, sectors 0-11 */
#define STM32F4_FLASH_SIZE 0x00100000u
#define STM32F4_SRAM_BASE 0x20000000u /* SRAM1 112 KiB + SRAM2 16 KiB, contiguous */
#define STM32F4_SRAM_SIZE 0x00020000u
#define STM32F4_CCM_BASE 0x10000000u /* 64 KiB core-coupled data RAM (no DMA access) */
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
    STM32F4_REG CPUID;   /* 0x00 */
    STM32F4_REG ICSR;    /* 0x04 */
    STM32F4_REG VTOR;    /* 0x08 */
    STM32F4_REG AIRCR;   /* 0x0C */
    STM32F4_REG SCR;     /* 0x10 */
    STM32F4_REG CCR;     /* 0x14 */
    STM32F4_REG SHPR[3]; /* 0x18 */
    STM32F4_REG SHCSR;   /* 0x24 */
    STM32F4_REG CFSR;    /* 0x28 MMFSR | BFSR << 8 | UFSR << 16 */
    STM32F4_REG HFSR;    /* 0x2C */
    STM32F4_REG DFSR;    /* 0x30 */
    STM32F4_REG MMFAR;   /* 0x34 */
    STM32F4_REG BFAR;    /* 0x38 */
    STM32F4_REG AFSR;    /* 0x3C */
} stm32f4_scb_t;

#define STM32F4_SCB ((stm32f4_scb_t *)STM32F4_SCB_BASE)
/* Coprocessor access control: CP10 and CP11 (the FPU) are bits 20-23. */
#define STM32F4_CPACR (*(STM32F4_REG *)STM32F4_CPACR_ADDR)
#define STM32F4_CPACR_CP10_CP11_FULL (0xFu << 20)

#define STM32F4_AIRCR_VECTKEY (0x05FAu << 16)
#define STM32F4_AIRCR_SYSRESETREQ (1u << 2)
#define STM32F4_CCR_DIV_0_TRP (1u << 4) /* trap integer division by zero */
#define STM32F4_SHCSR_MEMFAULTENA (1u << 16)
#define STM32F4_SHCSR_BUSFAULTENA (1u << 17)
#define STM32F4_SHCSR_USGFAULTENA (1u << 18)

/* ---------------------------------------------------------------------------------------
 * SysTick (ARMv7-M B3.3): 24-bit down counter */

#ifndef STM32F4_SYSTICK_BASE
#define STM32F4_SYSTICK_BASE 0xE000E010u
#endif

typedef struct {
    STM32F4_REG CTRL;  /* 0x00 CSR */
    STM32F4_REG LOAD;  /* 0x04 RVR */
    STM32F4_REG VAL;   /* 0x08 CVR: any write clears it */
    STM32F4_REG CALIB; /* 0x0C */
} stm32f4_systick_t;

#define STM32F4_SYSTICK ((stm32f4_systick_t *)STM32F4_SYSTICK_BASE)
#define STM32F4_SYSTICK_CTRL_ENABLE (1u << 0)
#define STM32F4_SYSTICK_CTRL_TICKINT (1u << 1)
#define STM32F4_SYSTICK_CTRL_CLKSOURCE (1u << 2) /* 1: processor clock, 0: HCLK / 8 */
#define STM32F4_SYSTICK_CTRL_COUNTFLAG (1u << 16)
#define STM32F4_SYSTICK_MAX 0x00FFFFFFu

/* ---------------------------------------------------------------------------------------
 * Reset and clock control (RM0090 section 7.3) */

#ifndef STM32F4_RCC_BASE
#define STM32F4_RCC_BASE 0x40023800u
#endif

typedef struct {
    STM32F4_REG CR;         /* 0x00 */
    STM32F4_REG PLLCFGR;    /* 0x04 */
    STM32F4_REG CFGR;       /* 0x08 */
    STM32F4_REG CIR;        /* 0x0C */
    STM32F4_REG AHB1RSTR;   /* 0x10 */
    STM32F4_REG AHB2RSTR;   /* 0x14 */
    STM32F4_REG AHB3RSTR;   /* 0x18 */
    uint32_t reserved0;     /* 0x1C */
    STM32F4_REG APB1RSTR;   /* 0x20 */
    STM32F4_REG APB2RSTR;   /* 0x24 */
    uint32_t reserved1[2];  /* 0x28 */
    STM32F4_REG AHB1ENR;    /* 0x30 */
    STM32F4_REG AHB2ENR;    /* 0x34 */
    STM32F4_REG AHB3ENR;    /* 0x38 */
    uint32_t reserved2;     /* 0x3C */
    STM32F4_REG APB1ENR;    /* 0x40 */
    STM32F4_REG APB2ENR;    /* 0x44 */
    uint32_t reserved3[2];  /* 0x48 */
    STM32F4_REG AHB1LPENR;  /* 0x50 */
    STM32F4_REG AHB2LPENR;  /* 0x54 */
    STM32F4_REG AHB3LPENR;  /* 0x58 */
    uint32_t reserved4;     /* 0x5C */
    STM32F4_REG APB1LPENR;  /* 0x60 */
    STM32F4_REG APB2LPENR;  /* 0x64 */
    uint32_t reserved5[2];  /* 0x68 */
    STM32F4_REG BDCR;       /* 0x70 */
    STM32F4_REG CSR;        /* 0x74 */
    uint32_t reserved6[2];  /* 0x78 */
    STM32F4_REG SSCGR;      /* 0x80 */
    STM32F4_REG PLLI2SCFGR; /* 0x84 */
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
#define STM32F4_RCC_AHB1ENR_GPIOAEN (1u << 0) /* GPIOx: bit x - 'A' */
#define STM32F4_RCC_AHB1ENR_CRCEN (1u << 12)
#define STM32F4_RCC_AHB1ENR_CCMDATARAMEN (1u << 20)
#define STM32F4_RCC_PLLCFGR_PLLM_SHIFT 0u
#define STM32F4_RCC_PLLCFGR_PLLM_MASK (0x3Fu << 0)
#define STM32F4_RCC_PLLCFGR_PLLN_SHIFT 6u
#define STM32F4_RCC_PLLCFGR_PLLN_MASK (0x1FFu << 6)
#define STM32F4_RCC_PLLCFGR_PLLP_SHIFT 16u
#define STM32F4_RCC_PLLCFGR_PLLP_MASK (3u << 16)
#define STM32F4_RCC_PLLCFGR_PLLQ_SHIFT 24u
#define STM32F4_RCC_PLLCFGR_PLLQ_MASK (0xFu << 24)
#define STM32F4_RCC_CFGR_SW_MASK 3u
#define STM32F4_RCC_CFGR_SW_HSI 0u
#define STM32F4_RCC_CFGR_SW_HSE 1u
#define STM32F4_RCC_CFGR_SWS_HSI (0u << 2)
#define STM32F4_RCC_CFGR_SWS_HSE (1u << 2)
#define STM32F4_RCC_CFGR_HPRE_SHIFT 4u
#define STM32F4_RCC_CFGR_HPRE_MASK (0xFu << 4)
#define STM32F4_RCC_CFGR_PPRE1_SHIFT 10u
#define STM32F4_RCC_CFGR_PPRE1_MASK (7u << 10)
#define STM32F4_RCC_CFGR_PPRE2_SHIFT 13u
#define STM32F4_RCC_CFGR_PPRE2_MASK (7u << 13)
/* PPREx encodings: 0xx = /1, 100 = /2, 101 = /4, 110 = /8, 111 = /16. */
#define STM32F4_RCC_PPRE_DIV1 0u
#define STM32F4_RCC_PPRE_DIV2 4u
#define STM32F4_RCC_PPRE_DIV4 5u
/* HPRE: 0xxx = /1, 1000 = /2 ... 1111 = /512 (no /32). */
#define STM32F4_RCC_HPRE_DIV1 0u
#define STM32F4_RCC_AHB1ENR_DMA2EN (1u << 22)
#define STM32F4_RCC_APB1ENR_TIM2EN (1u << 0)
#define STM32F4_RCC_APB1ENR_TIM5EN (1u << 3)
#define STM32F4_RCC_APB1ENR_CAN1EN (1u << 25)
#define STM32F4_RCC_APB1ENR_PWREN (1u << 28)
#define STM32F4_RCC_APB2ENR_ADC1EN (1u << 8)
#define STM32F4_RCC_CSR_LSION (1u << 0)
#define STM32F4_RCC_CSR_RMVF (1u << 24)
#define STM32F4_RCC_CSR_IWDGRSTF (1u << 29)

#define STM32F4_HSI_HZ 16000000u
#define STM32F4_HSE_HZ 8000000u /* the board's crystal */
#define STM32F4_LSI_HZ 32000u   /* nominal: 17-47 kHz over parts and temperature */

/* ---------------------------------------------------------------------------------------
 * Flash interface (RM0090 section 3.9) */

#ifndef STM32F4_FLASH_IF_BASE
#define STM32F4_FLASH_IF_BASE 0x40023C00u
#endif

typedef struct {
    STM32F4_REG ACR;     /* 0x00 */
    STM32F4_REG KEYR;    /* 0x04 */
    STM32F4_REG OPTKEYR; /* 0x08 */
    STM32F4_REG SR;      /* 0x0C */
    STM32F4_REG CR;      /* 0x10 */
    STM32F4_REG OPTCR;   /* 0x14 */
} stm32f4_flash_if_t;

#define STM32F4_FLASH_IF ((stm32f4_flash_if_t *)STM32F4_FLASH_IF_BASE)
#define STM32F4_FLASH_ACR_LATENCY_MASK 0x7u /* wait states: 5 at 168 MHz, 2.7-3.6 V */
#define STM32F4_FLASH_ACR_PRFTEN (1u << 8)
#define STM32F4_FLASH_ACR_ICEN (1u << 9)
#define STM32F4_FLASH_ACR_DCEN (1u << 10)
#define STM32F4_FLASH_ACR_ICRST (1u << 11)
#define STM32F4_FLASH_ACR_DCRST (1u << 12)
#define STM32F4_FLASH_KEY1 0x45670123u
#define STM32F4_FLASH_KEY2 0xCDEF89ABu
#define STM32F4_FLASH_SR_EOP (1u << 0)
#define STM32F4_FLASH_SR_OPERR (1u << 1)
#define STM32F4_FLASH_SR_WRPERR (1u << 4)
#define STM32F4_FLASH_SR_PGAERR (1u << 5)
#define STM32F4_FLASH_SR_PGPERR (1u << 6)
#define STM32F4_FLASH_SR_PGSERR (1u << 7)
#define STM32F4_FLASH_SR_BSY (1u << 16)
#define STM32F4_FLASH_SR_ERRORS                                                   \
    (STM32F4_FLASH_SR_OPERR | STM32F4_FLASH_SR_WRPERR | STM32F4_FLASH_SR_PGAERR | \
     STM32F4_FLASH_SR_PGPERR | STM32F4_FLASH_SR_PGSERR)
#define STM32F4_FLASH_CR_PG (1u << 0)
#define STM32F4_FLASH_CR_SER (1u << 1)
#define STM32F4_FLASH_CR_SNB_SHIFT 3u
#define STM32F4_FLASH_CR_SNB_MASK (0xFu << 3)
#define STM32F4_FLASH_CR_PSIZE_X32 (2u << 8)
#define STM32F4_FLASH_CR_PSIZE_MASK (3u << 8)
#define STM32F4_FLASH_CR_STRT (1u << 16)
#define STM32F4_FLASH_CR_LOCK (1u << 31)

/* The two configuration slots: sectors 1 and 2, 16 KiB each (the linker script keeps them
 * free and asserts the same addresses). A host test points the base at a RAM block. */
#ifndef STM32F4_CONFIG_BASE
#define STM32F4_CONFIG_BASE 0x08004000u
#endif
#define STM32F4_CONFIG_SLOT_SIZE 0x4000u
#define STM32F4_CONFIG_FIRST_SECTOR 1u

/* ---------------------------------------------------------------------------------------
 * Power control (RM0090 section 5.4) */

#ifndef STM32F4_PWR_BASE
#define STM32F4_PWR_BASE 0x40007000u
#endif

typedef struct {
    STM32F4_REG CR;  /* 0x00 */
    STM32F4_REG CSR; /* 0x04 */
} stm32f4_pwr_t;

#define STM32F4_PWR ((stm32f4_pwr_t *)STM32F4_PWR_BASE)
/* STM32F405/407: one VOS bit, 1 = scale 1 (needed above 144 MHz; also the reset value). */
#define STM32F4_PWR_CR_VOS (1u << 14)

/* ---------------------------------------------------------------------------------------
 * GPIO (RM0090 section 8.4): ports A-I, 0x400 apart */

#ifndef STM32F4_GPIOA_BASE
#define STM32F4_GPIOA_BASE 0x40020000u
#endif

typedef struct {
    STM32F4_REG MODER;   /* 0x00 2 bits per pin: 0 in, 1 out, 2 alternate, 3 analog */
    STM32F4_REG OTYPER;  /* 0x04 */
    STM32F4_REG OSPEEDR; /* 0x08 */
    STM32F4_REG PUPDR;   /* 0x0C */
    STM32F4_REG IDR;     /* 0x10 */
    STM32F4_REG ODR;     /* 0x14 */
    STM32F4_REG BSRR;    /* 0x18 set bits 0-15, reset bits 16-31 */
    STM32F4_REG LCKR;    /* 0x1C */
    STM32F4_REG AFR[2];  /* 0x20 AFRL, 0x24 AFRH: 4 bits per pin */
} stm32f4_gpio_t;

#define STM32F4_GPIO(port_index) \
    ((stm32f4_gpio_t *)(STM32F4_GPIOA_BASE + 0x400u * (uint32_t)(port_index)))

/* Port indices for STM32F4_GPIO and the RCC AHB1ENR enable bits. */
#define STM32F4_PORT_A 0u
#define STM32F4_PORT_B 1u
#define STM32F4_PORT_C 2u
#define STM32F4_GPIO_MODE_INPUT 0u
#define STM32F4_GPIO_MODE_OUTPUT 1u
#define STM32F4_GPIO_MODE_AF 2u
#define STM32F4_GPIO_MODE_ANALOG 3u
#define STM32F4_GPIO_SPEED_LOW 0u
#define STM32F4_GPIO_SPEED_FAST 2u
#define STM32F4_GPIO_PULL_UP 1u

/* ---------------------------------------------------------------------------------------
 * General-purpose timers TIM2-TIM5 (RM0090 section 18.4); TIM2 and TIM5 are 32-bit */

#ifndef STM32F4_TIM2_BASE
#define STM32F4_TIM2_BASE 0x40000000u
#endif
#ifndef STM32F4_TIM5_BASE
#define STM32F4_TIM5_BASE 0x40000C00u
#endif

typedef struct {
    STM32F4_REG CR1;    /* 0x00 */
    STM32F4_REG CR2;    /* 0x04 */
    STM32F4_REG SMCR;   /* 0x08 */
    STM32F4_REG DIER;   /* 0x0C */
    STM32F4_REG SR;     /* 0x10 flags rc_w0: write 0 to clear, 1 leaves */
    STM32F4_REG EGR;    /* 0x14 */
    STM32F4_REG CCMR1;  /* 0x18 */
    STM32F4_REG CCMR2;  /* 0x1C */
    STM32F4_REG CCER;   /* 0x20 */
    STM32F4_REG CNT;    /* 0x24 */
    STM32F4_REG PSC;    /* 0x28 */
    STM32F4_REG ARR;    /* 0x2C */
    uint32_t reserved0; /* 0x30 */
    STM32F4_REG CCR[4]; /* 0x34 */
    uint32_t reserved1; /* 0x44 */
    STM32F4_REG DCR;    /* 0x48 */
    STM32F4_REG DMAR;   /* 0x4C */
    STM32F4_REG OR;     /* 0x50 */
} stm32f4_tim_t;

#define STM32F4_TIM2 ((stm32f4_tim_t *)STM32F4_TIM2_BASE)
#define STM32F4_TIM5 ((stm32f4_tim_t *)STM32F4_TIM5_BASE)
#define STM32F4_TIM_CR1_CEN (1u << 0)
#define STM32F4_TIM_CR1_URS (1u << 2) /* only over/underflow sets UIF, not UG */
#define STM32F4_TIM_CR2_MMS_MASK (7u << 4)
#define STM32F4_TIM_CR2_MMS_UPDATE (2u << 4) /* TRGO = update event */
#define STM32F4_TIM_DIER_UIE (1u << 0)
#define STM32F4_TIM_SR_UIF (1u << 0)
#define STM32F4_TIM_EGR_UG (1u << 0)

/* ---------------------------------------------------------------------------------------
 * ADC (RM0090 section 13.13): ADC1 and the registers common to ADC1-3 */

#ifndef STM32F4_ADC1_BASE
#define STM32F4_ADC1_BASE 0x40012000u
#endif
#ifndef STM32F4_ADC_COMMON_BASE
#define STM32F4_ADC_COMMON_BASE 0x40012300u
#endif

typedef struct {
    STM32F4_REG SR;      /* 0x00 flags rc_w0 */
    STM32F4_REG CR1;     /* 0x04 */
    STM32F4_REG CR2;     /* 0x08 */
    STM32F4_REG SMPR1;   /* 0x0C channels 10-18, 3 bits each */
    STM32F4_REG SMPR2;   /* 0x10 channels 0-9 */
    STM32F4_REG JOFR[4]; /* 0x14 */
    STM32F4_REG HTR;     /* 0x24 */
    STM32F4_REG LTR;     /* 0x28 */
    STM32F4_REG SQR1;    /* 0x2C L (length - 1) bits 20-23, SQ13-SQ16 */
    STM32F4_REG SQR2;    /* 0x30 SQ7-SQ12 */
    STM32F4_REG SQR3;    /* 0x34 SQ1-SQ6, 5 bits each */
    STM32F4_REG JSQR;    /* 0x38 */
    STM32F4_REG JDR[4];  /* 0x3C */
    STM32F4_REG DR;      /* 0x4C */
} stm32f4_adc_t;

typedef struct {
    STM32F4_REG CSR; /* 0x00 */
    STM32F4_REG CCR; /* 0x04 */
    STM32F4_REG CDR; /* 0x08 */
} stm32f4_adc_common_t;

#define STM32F4_ADC1 ((stm32f4_adc_t *)STM32F4_ADC1_BASE)
#define STM32F4_ADC_COMMON ((stm32f4_adc_common_t *)STM32F4_ADC_COMMON_BASE)
#define STM32F4_ADC_SR_EOC (1u << 1)
#define STM32F4_ADC_SR_STRT (1u << 4)
#define STM32F4_ADC_SR_OVR (1u << 5)
#define STM32F4_ADC_CR1_SCAN (1u << 8)
#define STM32F4_ADC_CR1_RES_MASK (3u << 24) /* 00: 12 bits */
#define STM32F4_ADC_CR1_OVRIE (1u << 26)
#define STM32F4_ADC_CR2_ADON (1u << 0)
#define STM32F4_ADC_CR2_DMA (1u << 8)
#define STM32F4_ADC_CR2_DDS (1u << 9) /* DMA requests go on after the last transfer */
#define STM32F4_ADC_CR2_EXTSEL_SHIFT 24u
#define STM32F4_ADC_CR2_EXTSEL_TIM2_TRGO (6u << 24)
#define STM32F4_ADC_CR2_EXTEN_RISING (1u << 28)
#define STM32F4_ADC_SQR1_L_SHIFT 20u
#define STM32F4_ADC_CCR_ADCPRE_SHIFT 16u /* 00 /2, 01 /4, 10 /6, 11 /8 of PCLK2 */
#define STM32F4_ADC_CCR_ADCPRE_MASK (3u << 16)
#define STM32F4_ADC_MAX_HZ 36000000u      /* VDDA 2.4-3.6 V (datasheet) */
#define STM32F4_ADC_CONVERSION_CYCLES 12u /* 12-bit successive approximation */

/* ---------------------------------------------------------------------------------------
 * DMA controllers (RM0090 section 10.5): DMA2, 8 streams 0x18 apart from 0x10 */

#ifndef STM32F4_DMA2_BASE
#define STM32F4_DMA2_BASE 0x40026400u
#endif

typedef struct {
    STM32F4_REG CR;   /* 0x00 */
    STM32F4_REG NDTR; /* 0x04 */
    STM32F4_REG PAR;  /* 0x08 */
    STM32F4_REG M0AR; /* 0x0C */
    STM32F4_REG M1AR; /* 0x10 */
    STM32F4_REG FCR;  /* 0x14 */
} stm32f4_dma_stream_t;

typedef struct {
    STM32F4_REG LISR;          /* 0x00 streams 0-3 */
    STM32F4_REG HISR;          /* 0x04 streams 4-7 */
    STM32F4_REG LIFCR;         /* 0x08 write 1 to clear */
    STM32F4_REG HIFCR;         /* 0x0C */
    stm32f4_dma_stream_t S[8]; /* 0x10 */
} stm32f4_dma_t;

#define STM32F4_DMA2 ((stm32f4_dma_t *)STM32F4_DMA2_BASE)
/* Stream 0's flags in LISR / LIFCR. */
#define STM32F4_DMA_S0_FEIF (1u << 0)
#define STM32F4_DMA_S0_DMEIF (1u << 2)
#define STM32F4_DMA_S0_TEIF (1u << 3)
#define STM32F4_DMA_S0_HTIF (1u << 4)
#define STM32F4_DMA_S0_TCIF (1u << 5)
#define STM32F4_DMA_S0_ALL                                                                    \
    (STM32F4_DMA_S0_FEIF | STM32F4_DMA_S0_DMEIF | STM32F4_DMA_S0_TEIF | STM32F4_DMA_S0_HTIF | \
     STM32F4_DMA_S0_TCIF)
#define STM32F4_DMA_CR_EN (1u << 0)
#define STM32F4_DMA_CR_DMEIE (1u << 1)
#define STM32F4_DMA_CR_TEIE (1u << 2)
#define STM32F4_DMA_CR_HTIE (1u << 3)
#define STM32F4_DMA_CR_TCIE (1u << 4)
#define STM32F4_DMA_CR_DIR_P2M (0u << 6)
#define STM32F4_DMA_CR_CIRC (1u << 8)
#define STM32F4_DMA_CR_MINC (1u << 10)
#define STM32F4_DMA_CR_PSIZE_16 (1u << 11)
#define STM32F4_DMA_CR_MSIZE_16 (1u << 13)
#define STM32F4_DMA_CR_PL_HIGH (2u << 16)
#define STM32F4_DMA_CR_CHSEL_SHIFT 25u
#define STM32F4_DMA_NDTR_MAX 0xFFFFu

/* ---------------------------------------------------------------------------------------
 * bxCAN (RM0090 section 32.9): CAN1, which also holds the 28 filter banks */

#ifndef STM32F4_CAN1_BASE
#define STM32F4_CAN1_BASE 0x40006400u
#endif

typedef struct {
    STM32F4_REG TIR;  /* 0x00 */
    STM32F4_REG TDTR; /* 0x04 */
    STM32F4_REG TDLR; /* 0x08 */
    STM32F4_REG TDHR; /* 0x0C */
} stm32f4_can_tx_mailbox_t;

typedef struct {
    STM32F4_REG RIR;  /* 0x00 */
    STM32F4_REG RDTR; /* 0x04 */
    STM32F4_REG RDLR; /* 0x08 */
    STM32F4_REG RDHR; /* 0x0C */
} stm32f4_can_rx_mailbox_t;

typedef struct {
    STM32F4_REG FR1; /* 0x00 identifier (mask mode) */
    STM32F4_REG FR2; /* 0x04 mask */
} stm32f4_can_filter_t;

typedef struct {
    STM32F4_REG MCR;                /* 0x000 */
    STM32F4_REG MSR;                /* 0x004 */
    STM32F4_REG TSR;                /* 0x008 */
    STM32F4_REG RF0R;               /* 0x00C */
    STM32F4_REG RF1R;               /* 0x010 */
    STM32F4_REG IER;                /* 0x014 */
    STM32F4_REG ESR;                /* 0x018 */
    STM32F4_REG BTR;                /* 0x01C */
    uint32_t reserved0[88];         /* 0x020 */
    stm32f4_can_tx_mailbox_t TX[3]; /* 0x180 */
    stm32f4_can_rx_mailbox_t RX[2]; /* 0x1B0 FIFO 0, FIFO 1 output mailboxes */
    uint32_t reserved1[12];         /* 0x1D0 */
    STM32F4_REG FMR;                /* 0x200 */
    STM32F4_REG FM1R;               /* 0x204 */
    uint32_t reserved2;             /* 0x208 */
    STM32F4_REG FS1R;               /* 0x20C */
    uint32_t reserved3;             /* 0x210 */
    STM32F4_REG FFA1R;              /* 0x214 */
    uint32_t reserved4;             /* 0x218 */
    STM32F4_REG FA1R;               /* 0x21C */
    uint32_t reserved5[8];          /* 0x220 */
    stm32f4_can_filter_t FB[28];    /* 0x240 */
} stm32f4_can_t;

#define STM32F4_CAN1 ((stm32f4_can_t *)STM32F4_CAN1_BASE)
#define STM32F4_CAN_MCR_INRQ (1u << 0)
#define STM32F4_CAN_MCR_SLEEP (1u << 1)
#define STM32F4_CAN_MCR_TXFP (1u << 2)
#define STM32F4_CAN_MCR_RFLM (1u << 3)
#define STM32F4_CAN_MCR_NART (1u << 4)
#define STM32F4_CAN_MCR_AWUM (1u << 5)
#define STM32F4_CAN_MCR_ABOM (1u << 6)
#define STM32F4_CAN_MCR_TTCM (1u << 7)
#define STM32F4_CAN_MCR_DBF (1u << 16)
#define STM32F4_CAN_MSR_INAK (1u << 0)
#define STM32F4_CAN_MSR_SLAK (1u << 1)
#define STM32F4_CAN_MSR_ERRI (1u << 2)  /* rc_w1, as WKUI and SLAKI */
#define STM32F4_CAN_TSR_TME0 (1u << 26) /* TMEn = TME0 << n */
#define STM32F4_CAN_TSR_TME_ALL (7u << 26)
#define STM32F4_CAN_RF0R_FMP_MASK 3u
#define STM32F4_CAN_RF0R_FULL (1u << 3) /* rc_w1 */
#define STM32F4_CAN_RF0R_FOVR (1u << 4) /* rc_w1 */
#define STM32F4_CAN_RF0R_RFOM (1u << 5) /* set to release; hardware clears it when done */
#define STM32F4_CAN_IER_FMPIE0 (1u << 1)
#define STM32F4_CAN_IER_FOVIE0 (1u << 3)
#define STM32F4_CAN_IER_EPVIE (1u << 9)
#define STM32F4_CAN_IER_BOFIE (1u << 10)
#define STM32F4_CAN_IER_ERRIE (1u << 15)
#define STM32F4_CAN_ESR_EWGF (1u << 0)
#define STM32F4_CAN_ESR_EPVF (1u << 1)
#define STM32F4_CAN_ESR_BOFF (1u << 2)
#define STM32F4_CAN_ESR_TEC_SHIFT 16u
#define STM32F4_CAN_ESR_REC_SHIFT 24u
#define STM32F4_CAN_BTR_BRP_SHIFT 0u /* fields hold value - 1 */
#define STM32F4_CAN_BTR_TS1_SHIFT 16u
#define STM32F4_CAN_BTR_TS2_SHIFT 20u
#define STM32F4_CAN_BTR_SJW_SHIFT 24u
#define STM32F4_CAN_BTR_LBKM (1u << 30)
#define STM32F4_CAN_BTR_SILM (1u << 31)
/* TIR / RIR and the 32-bit filter registers share one layout. */
#define STM32F4_CAN_ID_TXRQ (1u << 0) /* TIR only */
#define STM32F4_CAN_ID_RTR (1u << 1)
#define STM32F4_CAN_ID_IDE (1u << 2)
#define STM32F4_CAN_ID_STID_SHIFT 21u
#define STM32F4_CAN_DTR_DLC_MASK 0xFu
#define STM32F4_CAN_FMR_FINIT (1u << 0)
#define STM32F4_CAN_FMR_CAN2SB_SHIFT 8u
#define STM32F4_CAN_FMR_CAN2SB_MASK (0x3Fu << 8)
#define STM32F4_CAN_FILTER_BANKS 28u

/* ---------------------------------------------------------------------------------------
 * Independent watchdog (RM0090 section 21.4) */

#ifndef STM32F4_IWDG_BASE
#define STM32F4_IWDG_BASE 0x40003000u
#endif

typedef struct {
    STM32F4_REG KR;  /* 0x00 */
    STM32F4_REG PR;  /* 0x04 divider 4 << PR, PR 0..6 */
    STM32F4_REG RLR; /* 0x08 12 bits */
    STM32F4_REG SR;  /* 0x0C */
} stm32f4_iwdg_t;

#define STM32F4_IWDG ((stm32f4_iwdg_t *)STM32F4_IWDG_BASE)
#define STM32F4_IWDG_KEY_RELOAD 0xAAAAu
#define STM32F4_IWDG_KEY_ACCESS 0x5555u
#define STM32F4_IWDG_KEY_START 0xCCCCu
#define STM32F4_IWDG_SR_PVU (1u << 0)
#define STM32F4_IWDG_SR_RVU (1u << 1)
#define STM32F4_IWDG_RLR_MAX 0xFFFu

/* ---------------------------------------------------------------------------------------
 * Debug MCU freeze control (RM0090 section 38.16) */

#ifndef STM32F4_DBGMCU_BASE
#define STM32F4_DBGMCU_BASE 0xE0042000u
#endif

typedef struct {
    STM32F4_REG IDCODE;  /* 0x00 */
    STM32F4_REG CR;      /* 0x04 */
    STM32F4_REG APB1_FZ; /* 0x08 */
    STM32F4_REG APB2_FZ; /* 0x0C */
} stm32f4_dbgmcu_t;

#define STM32F4_DBGMCU ((stm32f4_dbgmcu_t *)STM32F4_DBGMCU_BASE)
#define STM32F4_DBGMCU_APB1_FZ_IWDG_STOP (1u << 12)

/* ---------------------------------------------------------------------------------------
 * NVIC (ARMv7-M B3.4) */

#ifndef STM32F4_NVIC_BASE
#define STM32F4_NVIC_BASE 0xE000E100u
#endif

typedef struct {
    STM32F4_REG ISER[8]; /* 0x000 */
    uint32_t reserved0[24];
    STM32F4_REG ICER[8]; /* 0x080 */
    uint32_t reserved1[24];
    STM32F4_REG ISPR[8]; /* 0x100 */
    uint32_t reserved2[24];
    STM32F4_REG ICPR[8]; /* 0x180 */
    uint32_t reserved3[24];
    STM32F4_REG IABR[8]; /* 0x200 */
    uint32_t reserved4[56];
    volatile uint8_t IPR[240]; /* 0x300 one byte per line, top 4 bits implemented */
} stm32f4_nvic_t;

#define STM32F4_NVIC ((stm32f4_nvic_t *)STM32F4_NVIC_BASE)
#define STM32F4_NVIC_PRIO_BITS 4u

/* Interrupt lines (RM0090 table 61). */
#define STM32F4_IRQ_ADC 18u
#define STM32F4_IRQ_CAN1_TX 19u
#define STM32F4_IRQ_CAN1_RX0 20u
#define STM32F4_IRQ_CAN1_RX1 21u
#define STM32F4_IRQ_CAN1_SCE 22u
#define STM32F4_IRQ_TIM2 28u
#define STM32F4_IRQ_TIM5 50u
#define STM32F4_IRQ_DMA2_STREAM0 56u

/* Vector table: 16 system entries and 82 interrupt lines (RM0090 table 61, up to FPU = 81). */
#define STM32F4_IRQ_COUNT 82u
#define STM32F4_VECTOR_COUNT (16u + STM32F4_IRQ_COUNT)

#endif
