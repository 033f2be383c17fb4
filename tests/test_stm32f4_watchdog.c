/* hal/stm32f4/watchdog.c against fake registers: IWDG prescaler and reload for a range of
 * timeouts, the key sequence, the bounded wait for the update, and the reset cause. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>

#include <cmocka.h>

#include "hal_watchdog.h"

static int setup(void **state)
{
    (void)state;
    fake_stm32f4_reset();
    return 0;
}

static void assert_timeout(uint32_t timeout_ms, uint32_t pr, uint32_t rlr)
{
    fake_regs.iwdg.SR = STM32F4_IWDG_SR_PVU | STM32F4_IWDG_SR_RVU;
    assert_int_equal(hal_watchdog_start(timeout_ms), HAL_OK);
    assert_int_equal(fake_regs.iwdg.PR, pr);
    assert_int_equal(fake_regs.iwdg.RLR, rlr);
    /* (RLR + 1) x 4 << PR LSI periods of 1/32 ms. */
    assert_int_equal((rlr + 1u) * (4u << pr) / 32u, timeout_ms);
    assert_int_equal(fake_regs.iwdg.KR, STM32F4_IWDG_KEY_RELOAD); /* reloaded last */
}

static void test_prescaler_and_reload(void **state)
{
    (void)state;
    assert_timeout(1u, 0u, 7u);
    assert_timeout(100u, 0u, 799u);
    assert_timeout(512u, 0u, 4095u);
    assert_timeout(513u, 1u, 2051u);
    assert_timeout(1000u, 1u, 3999u);
    assert_timeout(2000u, 2u, 3999u);
    assert_timeout(3000u, 3u, 2999u);
    assert_timeout(4000u, 3u, 3999u);
    assert_true(fake_regs.dbgmcu.APB1_FZ & STM32F4_DBGMCU_APB1_FZ_IWDG_STOP);
}

static void test_out_of_range(void **state)
{
    (void)state;
    assert_int_equal(hal_watchdog_start(0u), HAL_ERROR_ARGUMENT);
    assert_int_equal(hal_watchdog_start(4001u), HAL_ERROR_ARGUMENT);
    assert_int_equal(fake_regs.iwdg.KR, 0u); /* not started */
}

static void test_update_timeout(void **state)
{
    (void)state;
    fake.iwdg_stuck = true;
    fake_regs.iwdg.SR = STM32F4_IWDG_SR_RVU;
    assert_int_equal(hal_watchdog_start(100u), HAL_ERROR_HARDWARE);
    /* Running either way: kicked so the old values give it time. */
    assert_int_equal(fake_regs.iwdg.KR, STM32F4_IWDG_KEY_RELOAD);
}

static void test_kick(void **state)
{
    (void)state;
    fake_regs.iwdg.KR = 0u;
    hal_watchdog_kick();
    assert_int_equal(fake_regs.iwdg.KR, STM32F4_IWDG_KEY_RELOAD);
}

static void test_reset_cause_read_once_and_cleared(void **state)
{
    (void)state;
    fake_regs.rcc.CSR = STM32F4_RCC_CSR_IWDGRSTF | (1u << 26) | STM32F4_RCC_CSR_LSION;
    assert_true(hal_watchdog_caused_reset());
    assert_true(fake_regs.rcc.CSR & STM32F4_RCC_CSR_RMVF);
    assert_true(fake_regs.rcc.CSR & STM32F4_RCC_CSR_LSION); /* left running */
    /* The hardware cleared the flags; the answer stays. */
    fake_regs.rcc.CSR = STM32F4_RCC_CSR_LSION;
    assert_true(hal_watchdog_caused_reset());
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(test_prescaler_and_reload, setup),
        cmocka_unit_test_setup(test_out_of_range, setup),
        cmocka_unit_test_setup(test_update_timeout, setup),
        cmocka_unit_test_setup(test_kick, setup),
        cmocka_unit_test_setup(test_reset_cause_read_once_and_cleared, setup),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
