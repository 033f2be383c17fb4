/* hal_watchdog.h on the STM32F405: the independent watchdog, clocked by the LSI.
 *
 * The counter runs at LSI / (4 << PR) and resets the chip when it reaches 0 from RLR + 1
 * (12 bits). The prescaler is the smallest for which the timeout fits, for the finest
 * reload step: at the nominal 32 kHz, PR 0 (8 counts a millisecond) to 512 ms, PR 1 to
 * 1024, PR 2 to 2048, PR 3 (1 a millisecond) to 4096. The LSI is only specified within
 * 17-47 kHz, so the real timeout lies between 0.68 and 1.9 times the one asked for: the
 * application's timeout must allow for that both ways.
 *
 * The reset cause is read from RCC_CSR once and the flags cleared (RMVF), so that the next
 * reset reports its own cause; later calls return what the first one saw. */
#include <stddef.h>

#include "hal_watchdog.h"
#include "stm32f4_cpu.h"
#include "stm32f4_regs.h"

#define WATCHDOG_ASSERT(name, condition) typedef char watchdog_assert_##name[(condition) ? 1 : -1]
WATCHDOG_ASSERT(iwdg_sr, offsetof(stm32f4_iwdg_t, SR) == 0x0C);
WATCHDOG_ASSERT(dbgmcu_apb1, offsetof(stm32f4_dbgmcu_t, APB1_FZ) == 0x08);

#define MIN_TIMEOUT_MS 1u
#define MAX_TIMEOUT_MS 4000u
#define MAX_PRESCALER_CODE 6u
/* A prescaler or reload update crosses into the LSI domain: 5 LSI cycles, under 300 us
 * even at 17 kHz; this is far more at any core clock. */
#define UPDATE_POLLS 1000000u

static bool reset_cause_known;
static bool reset_by_watchdog;

hal_status_t hal_watchdog_start(uint32_t timeout_ms)
{
    if (timeout_ms < MIN_TIMEOUT_MS || timeout_ms > MAX_TIMEOUT_MS) {
        return HAL_ERROR_ARGUMENT;
    }
    uint32_t code = 0u;
    uint64_t counts = 0u;
    for (; code <= MAX_PRESCALER_CODE; code++) {
        counts = (uint64_t)timeout_ms * STM32F4_LSI_HZ / (1000u * (4u << code));
        if (counts <= STM32F4_IWDG_RLR_MAX + 1u) {
            break;
        }
    }
    if (counts == 0u) {
        counts = 1u;
    }

    /* A debugger halting the core stops the countdown instead of resetting the board. */
    STM32F4_DBGMCU->APB1_FZ |= STM32F4_DBGMCU_APB1_FZ_IWDG_STOP;
    stm32f4_iwdg_t *iwdg = STM32F4_IWDG;
    /* Started first: the start turns the LSI on, and the register updates below complete
     * only with it running. If it was running already, the reload gives the update time
     * under the old timeout. */
    iwdg->KR = STM32F4_IWDG_KEY_RELOAD;
    iwdg->KR = STM32F4_IWDG_KEY_START;
    iwdg->KR = STM32F4_IWDG_KEY_ACCESS;
    iwdg->PR = code;
    iwdg->RLR = (uint32_t)counts - 1u;
    bool updated =
        stm32f4_wait_bits(&iwdg->SR, STM32F4_IWDG_SR_PVU | STM32F4_IWDG_SR_RVU, 0u, UPDATE_POLLS);
    iwdg->KR = STM32F4_IWDG_KEY_RELOAD;
    return updated ? HAL_OK : HAL_ERROR_HARDWARE;
}

void hal_watchdog_kick(void)
{
    STM32F4_IWDG->KR = STM32F4_IWDG_KEY_RELOAD;
}

bool hal_watchdog_caused_reset(void)
{
    if (!reset_cause_known) {
        reset_by_watchdog = (STM32F4_RCC->CSR & STM32F4_RCC_CSR_IWDGRSTF) != 0u;
        STM32F4_RCC->CSR |= STM32F4_RCC_CSR_RMVF;
        reset_cause_known = true;
    }
    return reset_by_watchdog;
}
