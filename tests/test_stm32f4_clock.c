/* hal/stm32f4/clock.c and time.c against fake registers (tests/stm32f4/): the clock tree's
 * register values, its fallback to the HSI when a ready flag never comes, the pins, the
 * fault LED, and the 64-bit microsecond time base across TIM5 wraps. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>

#include <cmocka.h>

#include "hal_board.h"
#include "hal_time.h"
#include "stm32f4_board.h"

static int setup(void **state)
{
    (void)state;
    fake_stm32f4_reset();
    return 0;
}

static uint32_t moder_field(uint32_t port, uint32_t pin)
{
    return (STM32F4_GPIO(port)->MODER >> (2u * pin)) & 3u;
}

static void test_pll_168_mhz(void **state)
{
    (void)state;
    assert_int_equal(hal_board_init(), HAL_OK);
    /* M 4, N 168 (0xA8 << 6), P 2 (field 0), source HSE (bit 22), Q 7 (bits 24-27); the
     * reserved bit 29 of the reset value 0x24003010 kept. */
    assert_int_equal(fake_regs.rcc.PLLCFGR, 0x27402A04u);
    assert_true(fake_regs.rcc.CR & STM32F4_RCC_CR_HSEON);
    assert_true(fake_regs.rcc.CR & STM32F4_RCC_CR_PLLON);
    /* SW = SWS = PLL, HPRE /1, PPRE1 /4 (101 at bit 10), PPRE2 /2 (100 at bit 13). */
    assert_int_equal(fake_regs.rcc.CFGR, 0x0000940Au);
    /* 5 wait states, prefetch, instruction and data caches. */
    assert_int_equal(fake_regs.flash_if.ACR, 0x00000705u);
    assert_true(fake_regs.pwr.CR & STM32F4_PWR_CR_VOS);
    assert_int_equal(stm32f4_sysclk_hz(), 168000000u);
    assert_int_equal(stm32f4_hclk_hz(), 168000000u);
    assert_int_equal(stm32f4_pclk1_hz(), 42000000u);
    assert_int_equal(stm32f4_pclk2_hz(), 84000000u);
    assert_int_equal(stm32f4_apb1_timer_hz(), 84000000u);
}

static void test_peripheral_clocks(void **state)
{
    (void)state;
    assert_int_equal(hal_board_init(), HAL_OK);
    assert_int_equal(fake_regs.rcc.AHB1ENR, (1u << 0) | (1u << 1) | (1u << 2) | (1u << 22));
    assert_int_equal(fake_regs.rcc.APB1ENR, (1u << 0) | (1u << 3) | (1u << 25) | (1u << 28));
    assert_int_equal(fake_regs.rcc.APB2ENR, 1u << 8);
}

static void assert_on_hsi(void)
{
    assert_int_equal(fake_regs.rcc.CFGR & 0xFFFFu, 0u); /* SW, SWS HSI; buses /1 */
    assert_false(fake_regs.rcc.CR & (STM32F4_RCC_CR_HSEON | STM32F4_RCC_CR_PLLON));
    assert_int_equal(stm32f4_sysclk_hz(), 16000000u);
    assert_int_equal(stm32f4_pclk1_hz(), 16000000u);
    assert_int_equal(stm32f4_apb1_timer_hz(), 16000000u);
    /* Still set up: the LED can show the fault, time runs at 1 MHz from 16 MHz. */
    assert_int_equal(moder_field(STM32F4_PORT_C, 13u), STM32F4_GPIO_MODE_OUTPUT);
    assert_int_equal(fake_regs.tim5.PSC, 15u);
    assert_true(fake_regs.tim5.CR1 & STM32F4_TIM_CR1_CEN);
}

static void test_hse_timeout_stays_on_hsi(void **state)
{
    (void)state;
    fake.hse_dead = true;
    assert_int_equal(hal_board_init(), HAL_ERROR_HARDWARE);
    assert_on_hsi();
    assert_false(fake_regs.rcc.CR & STM32F4_RCC_CR_PLLON);
    assert_true(fake.polls >= 500000u); /* bounded, and not given up at once */
    assert_true(fake.polls < 1000000u);
}

static void test_pll_timeout_stays_on_hsi(void **state)
{
    (void)state;
    fake.pll_dead = true;
    assert_int_equal(hal_board_init(), HAL_ERROR_HARDWARE);
    assert_on_hsi();
}

static void test_switch_timeout_stays_on_hsi(void **state)
{
    (void)state;
    fake.switch_dead = true;
    assert_int_equal(hal_board_init(), HAL_ERROR_HARDWARE);
    /* SWS never moved from the HSI; SW is back on it and the dividers undone. */
    assert_int_equal(fake_regs.rcc.CFGR & STM32F4_RCC_CFGR_SW_MASK, STM32F4_RCC_CFGR_SW_HSI);
    assert_on_hsi();
}

static void test_pins(void **state)
{
    (void)state;
    assert_int_equal(hal_board_init(), HAL_OK);
    /* PA0-PA7 analog, the debug port PA13-PA15 untouched. */
    assert_int_equal(STM32F4_GPIO(STM32F4_PORT_A)->MODER, 0xA800FFFFu);
    assert_int_equal(STM32F4_GPIO(STM32F4_PORT_A)->PUPDR, 0x64000000u);
    /* PB0-PB1 analog, PB3-PB4 debug port untouched, PB8/PB9 AF9. */
    assert_int_equal(STM32F4_GPIO(STM32F4_PORT_B)->MODER, 0x000A028Fu);
    assert_int_equal(STM32F4_GPIO(STM32F4_PORT_B)->AFR[1], 0x00000099u);
    assert_int_equal(STM32F4_GPIO(STM32F4_PORT_B)->AFR[0], 0u);
    assert_int_equal((STM32F4_GPIO(STM32F4_PORT_B)->OSPEEDR >> 18) & 3u, STM32F4_GPIO_SPEED_FAST);
    /* PB4's reset pull-up kept, PB8 (CAN RX) pulled up to recessive. */
    assert_int_equal(STM32F4_GPIO(STM32F4_PORT_B)->PUPDR, 0x00010100u);
    /* PC0-PC3 analog, PC13 output, push-pull, low speed. */
    assert_int_equal(STM32F4_GPIO(STM32F4_PORT_C)->MODER, 0x040000FFu);
    assert_int_equal(STM32F4_GPIO(STM32F4_PORT_C)->OTYPER, 0u);
    assert_int_equal(STM32F4_GPIO(STM32F4_PORT_C)->OSPEEDR, 0u);
}

static void test_fault_led_active_low(void **state)
{
    (void)state;
    assert_int_equal(hal_board_init(), HAL_OK);
    /* Off at init: PC13 driven high. */
    assert_int_equal(STM32F4_GPIO(STM32F4_PORT_C)->BSRR, 1u << 13);
    hal_fault_led_set(true);
    assert_int_equal(STM32F4_GPIO(STM32F4_PORT_C)->BSRR, 1u << (13 + 16));
    hal_fault_led_set(false);
    assert_int_equal(STM32F4_GPIO(STM32F4_PORT_C)->BSRR, 1u << 13);
}

static void test_idle_waits_for_interrupt(void **state)
{
    (void)state;
    hal_board_idle();
    assert_int_equal(fake.wfe_calls, 1u);
}

static void test_time_base_configuration(void **state)
{
    (void)state;
    assert_int_equal(hal_board_init(), HAL_OK);
    assert_int_equal(fake_regs.tim5.PSC, 83u); /* 84 MHz / 84 = 1 MHz */
    assert_int_equal(fake_regs.tim5.ARR, 0xFFFFFFFFu);
    assert_int_equal(fake_regs.tim5.CR1, STM32F4_TIM_CR1_URS | STM32F4_TIM_CR1_CEN);
    assert_int_equal(fake_regs.tim5.DIER, STM32F4_TIM_DIER_UIE);
    assert_true(fake_regs.tim5.EGR & STM32F4_TIM_EGR_UG);
    assert_int_equal(fake_regs.nvic.ISER[1], 1u << (50 - 32));
    assert_int_equal(fake_regs.nvic.IPR[50], STM32F4_PRIORITY_TIME << 4);
}

static void test_time_extends_across_wraps(void **state)
{
    (void)state;
    assert_int_equal(hal_board_init(), HAL_OK);
    fake_regs.tim5.CNT = 1234u;
    assert_int_equal(hal_time_us(), 1234u);
    fake_regs.tim5.CNT = 0xFFFFFFF0u;
    assert_int_equal(hal_time_us(), 0xFFFFFFF0u);

    /* Wrapped, its interrupt not yet taken (the reader runs in a more urgent handler):
     * the pending flag counts. */
    fake_regs.tim5.CNT = 5u;
    fake_regs.tim5.SR = STM32F4_TIM_SR_UIF;
    assert_int_equal(hal_time_us(), (1ull << 32) + 5u);
    assert_false(fake.irq_masked);

    stm32f4_tim5_irq_handler();
    assert_false(fake_regs.tim5.SR & STM32F4_TIM_SR_UIF);
    assert_int_equal(hal_time_us(), (1ull << 32) + 5u);

    /* A spurious entry without the flag does not count. */
    stm32f4_tim5_irq_handler();
    fake_regs.tim5.CNT = 7u;
    assert_int_equal(hal_time_us(), (1ull << 32) + 7u);

    fake_regs.tim5.SR = STM32F4_TIM_SR_UIF;
    stm32f4_tim5_irq_handler();
    fake_regs.tim5.CNT = 0u;
    assert_int_equal(hal_time_us(), 2ull << 32);
    assert_false(fake.irq_masked);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(test_pll_168_mhz, setup),
        cmocka_unit_test_setup(test_peripheral_clocks, setup),
        cmocka_unit_test_setup(test_hse_timeout_stays_on_hsi, setup),
        cmocka_unit_test_setup(test_pll_timeout_stays_on_hsi, setup),
        cmocka_unit_test_setup(test_switch_timeout_stays_on_hsi, setup),
        cmocka_unit_test_setup(test_pins, setup),
        cmocka_unit_test_setup(test_fault_led_active_low, setup),
        cmocka_unit_test_setup(test_idle_waits_for_interrupt, setup),
        cmocka_unit_test_setup(test_time_base_configuration, setup),
        cmocka_unit_test_setup(test_time_extends_across_wraps, setup),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
