/* hal_time.h on the STM32F405: TIM5, a 32-bit counter at 1 MHz, wraps every 71.6 minutes;
 * its update interrupt counts the wraps into the upper 32 bits.
 *
 * Why an interrupt and not only a read-twice scheme: the extension must not depend on how
 * often anybody reads the time (the board may idle between sessions for longer than a wrap).
 * Why the reader still checks the update flag: it is called from interrupt handlers of
 * higher priority than TIM5's (the frame time stamps), and with interrupts masked; there
 * a wrap may have happened whose handler has not run yet. Inside one masked section the
 * reader takes the wrap count and the counter, and if the update flag is pending it counts
 * that wrap itself and reads the counter again, which is then surely past the wrap. The
 * handler clears the flag and counts in one masked section, so no reader sees one without
 * the other. */
#include <stddef.h>

#include "hal_time.h"
#include "stm32f4_board.h"
#include "stm32f4_cpu.h"
#include "stm32f4_regs.h"

#define TIME_ASSERT(name, condition) typedef char time_assert_##name[(condition) ? 1 : -1]
TIME_ASSERT(tim_sr, offsetof(stm32f4_tim_t, SR) == 0x10);
TIME_ASSERT(tim_cnt, offsetof(stm32f4_tim_t, CNT) == 0x24);
TIME_ASSERT(tim_arr, offsetof(stm32f4_tim_t, ARR) == 0x2C);
TIME_ASSERT(tim_ccr, offsetof(stm32f4_tim_t, CCR) == 0x34);
TIME_ASSERT(tim_or, offsetof(stm32f4_tim_t, OR) == 0x50);

#define TICK_HZ 1000000u

static volatile uint32_t wraps;

void stm32f4_time_start(void)
{
    stm32f4_tim_t *tim = STM32F4_TIM5;
    tim->CR1 = 0u;
    /* Every clock the board runs (84 MHz from the PLL, 16 MHz on the HSI) is whole MHz. */
    tim->PSC = stm32f4_apb1_timer_hz() / TICK_HZ - 1u;
    tim->ARR = 0xFFFFFFFFu;
    tim->CNT = 0u;
    /* URS: the update generated to load the prescaler must not count as a wrap. */
    tim->CR1 = STM32F4_TIM_CR1_URS;
    tim->EGR = STM32F4_TIM_EGR_UG;
    tim->SR = 0u;
    wraps = 0u;
    tim->DIER = STM32F4_TIM_DIER_UIE;
    stm32f4_nvic_enable(STM32F4_IRQ_TIM5, STM32F4_PRIORITY_TIME);
    tim->CR1 = STM32F4_TIM_CR1_URS | STM32F4_TIM_CR1_CEN;
}

void stm32f4_tim5_irq_handler(void)
{
    uint32_t saved = stm32f4_irq_save();
    if ((STM32F4_TIM5->SR & STM32F4_TIM_SR_UIF) != 0u) {
        STM32F4_TIM5->SR = ~STM32F4_TIM_SR_UIF;
        wraps++;
    }
    stm32f4_irq_restore(saved);
}

uint64_t hal_time_us(void)
{
    uint32_t saved = stm32f4_irq_save();
    uint32_t high = wraps;
    uint32_t count = STM32F4_TIM5->CNT;
    if ((STM32F4_TIM5->SR & STM32F4_TIM_SR_UIF) != 0u) {
        count = STM32F4_TIM5->CNT;
        high++;
    }
    stm32f4_irq_restore(saved);
    return ((uint64_t)high << 32) | count;
}
