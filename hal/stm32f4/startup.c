/* STM32F405 vector table, reset handler and fault entry: see startup.h. */
#include <stddef.h>
#include <stdint.h>

#include "stack_paint.h"
#include "startup.h"
#include "stm32f4_regs.h"

/* Compile-time checks of the register layouts (C99 has no _Static_assert). */
#define STARTUP_ASSERT(name, condition) typedef char startup_assert_##name[(condition) ? 1 : -1]
STARTUP_ASSERT(scb_bfar, offsetof(stm32f4_scb_t, BFAR) == 0x38);
STARTUP_ASSERT(rcc_ahb1enr, offsetof(stm32f4_rcc_t, AHB1ENR) == 0x30);
STARTUP_ASSERT(rcc_apb1enr, offsetof(stm32f4_rcc_t, APB1ENR) == 0x40);
STARTUP_ASSERT(rcc_bdcr, offsetof(stm32f4_rcc_t, BDCR) == 0x70);
STARTUP_ASSERT(rcc_plli2s, offsetof(stm32f4_rcc_t, PLLI2SCFGR) == 0x84);
STARTUP_ASSERT(flash_optcr, offsetof(stm32f4_flash_if_t, OPTCR) == 0x14);
STARTUP_ASSERT(gpio_afr, offsetof(stm32f4_gpio_t, AFR) == 0x20);
STARTUP_ASSERT(systick_calib, offsetof(stm32f4_systick_t, CALIB) == 0x0C);

/* Linker script symbols. */
extern uint32_t __stack_end[];
extern uint32_t _sidata[]; /* load address of .data in flash */
extern uint32_t _sdata[];
extern uint32_t _edata[];
extern uint32_t _sbss[];
extern uint32_t _ebss[];

void stm32f4_reset_handler(void);
void stm32f4_fault_entry(void);

/* ---------------------------------------------------------------------------------------
 * Default hooks */

__attribute__((weak)) void stm32f4_platform_init(void)
{
}

__attribute__((weak)) void stm32f4_platform_exit(int status)
{
    (void)status;
    for (;;) {
        __asm__ volatile("wfi");
    }
}

__attribute__((weak)) void stm32f4_fault(const stm32f4_exception_frame_t *frame, uint32_t exception)
{
    (void)frame;
    (void)exception;
    for (;;) {
        __asm__ volatile("wfi");
    }
}

/* Every exception without a handler of its own: find the frame on whichever stack was in
 * use (EXC_RETURN bit 2), pass it and IPSR to stm32f4_fault. */
__attribute__((naked)) void stm32f4_fault_entry(void)
{
    __asm__ volatile("tst lr, #4\n"
                     "ite eq\n"
                     "mrseq r0, msp\n"
                     "mrsne r0, psp\n"
                     "mrs r1, ipsr\n"
                     "b stm32f4_fault\n");
}

/* ---------------------------------------------------------------------------------------
 * Reset */

/* The copy and clear loops go through volatile pointers so the compiler cannot turn them
 * into library calls that might run before the FPU is enabled or .data is valid. */
__attribute__((noreturn)) void stm32f4_reset_handler(void)
{
    /* First, before the compiler could emit any VFP instruction: full access to CP10 and
     * CP11, then barriers so the next instruction sees the FPU enabled. */
    STM32F4_CPACR |= STM32F4_CPACR_CP10_CP11_FULL;
    __asm__ volatile("dsb\n"
                     "isb\n" ::
                         : "memory");

    const volatile uint32_t *source = _sidata;
    for (volatile uint32_t *p = _sdata; p < _edata; p++) {
        *p = *source++;
    }
    for (volatile uint32_t *p = _sbss; p < _ebss; p++) {
        *p = 0u;
    }
    (void)stack_paint();

    /* Divide by zero traps instead of returning 0; MemManage, BusFault and UsageFault get
     * their own exception numbers instead of escalating to HardFault. */
    STM32F4_SCB->CCR |= STM32F4_CCR_DIV_0_TRP;
    STM32F4_SCB->SHCSR |=
        STM32F4_SHCSR_MEMFAULTENA | STM32F4_SHCSR_BUSFAULTENA | STM32F4_SHCSR_USGFAULTENA;

    stm32f4_platform_init();
    stm32f4_platform_exit(main());
    for (;;) {
        __asm__ volatile("wfi");
    }
}

/* ---------------------------------------------------------------------------------------
 * Vector table: initial stack pointer, then the handlers (RM0090 table 61). Interrupt lines
 * a driver will need get a weak name of their own here; the rest share the fault entry. */

#define WEAK_HANDLER __attribute__((weak, alias("stm32f4_fault_entry")))
void stm32f4_nmi_handler(void) WEAK_HANDLER;
void stm32f4_hardfault_handler(void) WEAK_HANDLER;
void stm32f4_memmanage_handler(void) WEAK_HANDLER;
void stm32f4_busfault_handler(void) WEAK_HANDLER;
void stm32f4_usagefault_handler(void) WEAK_HANDLER;
void stm32f4_svc_handler(void) WEAK_HANDLER;
void stm32f4_debugmon_handler(void) WEAK_HANDLER;
void stm32f4_pendsv_handler(void) WEAK_HANDLER;
void stm32f4_systick_handler(void) WEAK_HANDLER;
void stm32f4_adc_irq_handler(void) WEAK_HANDLER;          /* IRQ 18 */
void stm32f4_can1_tx_irq_handler(void) WEAK_HANDLER;      /* IRQ 19 */
void stm32f4_can1_rx0_irq_handler(void) WEAK_HANDLER;     /* IRQ 20 */
void stm32f4_can1_rx1_irq_handler(void) WEAK_HANDLER;     /* IRQ 21 */
void stm32f4_can1_sce_irq_handler(void) WEAK_HANDLER;     /* IRQ 22 */
void stm32f4_tim2_irq_handler(void) WEAK_HANDLER;         /* IRQ 28 */
void stm32f4_tim5_irq_handler(void) WEAK_HANDLER;         /* IRQ 50 */
void stm32f4_dma2_stream0_irq_handler(void) WEAK_HANDLER; /* IRQ 56 */

typedef union {
    void (*handler)(void);
    uint32_t *stack;
} vector_t;

/* Interrupt lines without a name above. */
#define IRQ_DEFAULT                    \
    {                                  \
        .handler = stm32f4_fault_entry \
    }

__attribute__((section(".isr_vector"), used))
const vector_t stm32f4_vectors[STM32F4_VECTOR_COUNT] = {
    {.stack = __stack_end},                  /* 0 */
    {.handler = stm32f4_reset_handler},      /* 1 */
    {.handler = stm32f4_nmi_handler},        /* 2 */
    {.handler = stm32f4_hardfault_handler},  /* 3 */
    {.handler = stm32f4_memmanage_handler},  /* 4 */
    {.handler = stm32f4_busfault_handler},   /* 5 */
    {.handler = stm32f4_usagefault_handler}, /* 6 */
    {.handler = NULL},                       /* 7 */
    {.handler = NULL},                       /* 8 */
    {.handler = NULL},                       /* 9 */
    {.handler = NULL},                       /* 10 */
    {.handler = stm32f4_svc_handler},        /* 11 */
    {.handler = stm32f4_debugmon_handler},   /* 12 */
    {.handler = NULL},                       /* 13 */
    {.handler = stm32f4_pendsv_handler},     /* 14 */
    {.handler = stm32f4_systick_handler},    /* 15 */
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT, /* IRQ 0-5 */
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT, /* IRQ 6-11 */
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT,                               /* IRQ 12-17 */
    {.handler = stm32f4_adc_irq_handler},      /* IRQ 18 */
    {.handler = stm32f4_can1_tx_irq_handler},  /* IRQ 19 */
    {.handler = stm32f4_can1_rx0_irq_handler}, /* IRQ 20 */
    {.handler = stm32f4_can1_rx1_irq_handler}, /* IRQ 21 */
    {.handler = stm32f4_can1_sce_irq_handler}, /* IRQ 22 */
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT,                           /* IRQ 23-27 */
    {.handler = stm32f4_tim2_irq_handler}, /* IRQ 28 */
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT, /* IRQ 29-34 */
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT, /* IRQ 35-40 */
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT, /* IRQ 41-46 */
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT,                           /* IRQ 47-49 */
    {.handler = stm32f4_tim5_irq_handler}, /* IRQ 50 */
    IRQ_DEFAULT,
    IRQ_DEFAULT, /* IRQ 51-52 */
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT,                                   /* IRQ 53-55 */
    {.handler = stm32f4_dma2_stream0_irq_handler}, /* IRQ 56 */
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT, /* IRQ 57-62 */
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT, /* IRQ 63-68 */
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT, /* IRQ 69-74 */
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT,
    IRQ_DEFAULT, /* IRQ 75-80 */
    IRQ_DEFAULT, /* IRQ 81 (FPU) */
};
