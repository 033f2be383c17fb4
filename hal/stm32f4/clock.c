/* hal_board.h on the STM32F405: clock tree, peripheral clocks, pins, fault LED.
 *
 * 8 MHz HSE / M 4 = 2 MHz VCO input (RM0090 6.3.2 recommends 2 MHz, to limit PLL jitter),
 * x N 168 = 336 MHz VCO (100-432 MHz), / P 2 = 168 MHz
 * SYSCLK, / Q 7 = 48 MHz for USB and SDIO. AHB /1 = 168 MHz, APB1 /4 = 42 MHz (limit 42),
 * APB2 /2 = 84 MHz (limit 84); the APB1 timers run at 84 MHz.
 *
 * Every ready flag is polled a bounded number of times. If the crystal does not start, the
 * PLL does not lock or the switch is not acknowledged, the clock tree is put back on the
 * 16 MHz HSI with undivided buses and hal_board_init reports HAL_ERROR_HARDWARE after still
 * setting up the pins and the time base: the application can light the fault LED, and the
 * other drivers derive their dividers from the clocks actually running (stm32f4_board.h). */
#include <stddef.h>

#include "board_pins.h"
#include "hal_board.h"
#include "stm32f4_board.h"
#include "stm32f4_cpu.h"
#include "stm32f4_regs.h"

#define CLOCK_ASSERT(name, condition) typedef char clock_assert_##name[(condition) ? 1 : -1]
CLOCK_ASSERT(rcc_apb2enr, offsetof(stm32f4_rcc_t, APB2ENR) == 0x44);
CLOCK_ASSERT(rcc_csr, offsetof(stm32f4_rcc_t, CSR) == 0x74);
CLOCK_ASSERT(flash_cr, offsetof(stm32f4_flash_if_t, CR) == 0x10);
CLOCK_ASSERT(pwr_csr, offsetof(stm32f4_pwr_t, CSR) == 0x04);
CLOCK_ASSERT(gpio_bsrr, offsetof(stm32f4_gpio_t, BSRR) == 0x18);
CLOCK_ASSERT(nvic_icer, offsetof(stm32f4_nvic_t, ICER) == 0x080);
CLOCK_ASSERT(nvic_ipr, offsetof(stm32f4_nvic_t, IPR) == 0x300);

#define PLL_M 4u
#define PLL_N 168u
#define PLL_P 2u
#define PLL_Q 7u
#define FLASH_WAIT_STATES 5u /* 150-168 MHz at 2.7-3.6 V (RM0090 3.5.1) */

/* Poll bounds. A poll costs at least ~5 core cycles, so at the 16 MHz HSI these are at least
 * 150 ms for the crystal (it starts in ~2 ms), the same for the PLL (lock in ~0.2 ms) and
 * 30 ms for the switch (a few cycles). */
#define HSE_POLLS 500000u
#define PLL_POLLS 500000u
#define SWITCH_POLLS 100000u

/* The fields hal_board_init sets, and the reserved bits in between that must keep their
 * reset values. */
#define PLLCFGR_FIELDS                                                \
    (STM32F4_RCC_PLLCFGR_PLLM_MASK | STM32F4_RCC_PLLCFGR_PLLN_MASK |  \
     STM32F4_RCC_PLLCFGR_PLLP_MASK | STM32F4_RCC_PLLCFGR_PLLSRC_HSE | \
     STM32F4_RCC_PLLCFGR_PLLQ_MASK)
#define CFGR_BUS_FIELDS \
    (STM32F4_RCC_CFGR_HPRE_MASK | STM32F4_RCC_CFGR_PPRE1_MASK | STM32F4_RCC_CFGR_PPRE2_MASK)

static void enable_peripheral_clocks(void)
{
    stm32f4_rcc_t *rcc = STM32F4_RCC;
    rcc->AHB1ENR |= (STM32F4_RCC_AHB1ENR_GPIOAEN << STM32F4_PORT_A) |
                    (STM32F4_RCC_AHB1ENR_GPIOAEN << STM32F4_PORT_B) |
                    (STM32F4_RCC_AHB1ENR_GPIOAEN << STM32F4_PORT_C) | STM32F4_RCC_AHB1ENR_DMA2EN;
    rcc->APB1ENR |= STM32F4_RCC_APB1ENR_PWREN | STM32F4_RCC_APB1ENR_TIM2EN |
                    STM32F4_RCC_APB1ENR_TIM5EN | STM32F4_RCC_APB1ENR_CAN1EN;
    rcc->APB2ENR |= STM32F4_RCC_APB2ENR_ADC1EN;
    /* Errata ES0182 ("delay after an RCC peripheral clock enabling"): a peripheral may be
     * accessed only two bus cycles after its clock is enabled; a read-back provides them. */
    (void)rcc->APB2ENR;
}

/* Back to the reset state of the tree: HSI, undivided buses, PLL and HSE off. */
static void fall_back_to_hsi(void)
{
    stm32f4_rcc_t *rcc = STM32F4_RCC;
    rcc->CFGR =
        (rcc->CFGR & ~(STM32F4_RCC_CFGR_SW_MASK | CFGR_BUS_FIELDS)) | STM32F4_RCC_CFGR_SW_HSI;
    (void)stm32f4_wait_bits(&rcc->CFGR, STM32F4_RCC_CFGR_SWS_MASK, STM32F4_RCC_CFGR_SWS_HSI,
                            SWITCH_POLLS);
    rcc->CR &= ~(STM32F4_RCC_CR_PLLON | STM32F4_RCC_CR_HSEON);
}

static hal_status_t clock_tree_init(void)
{
    stm32f4_rcc_t *rcc = STM32F4_RCC;

    /* Scale 1 is required above 144 MHz and may only be changed while the PLL is off. */
    STM32F4_PWR->CR |= STM32F4_PWR_CR_VOS;

    rcc->CR |= STM32F4_RCC_CR_HSEON;
    if (!stm32f4_wait_bits(&rcc->CR, STM32F4_RCC_CR_HSERDY, STM32F4_RCC_CR_HSERDY, HSE_POLLS)) {
        fall_back_to_hsi();
        return HAL_ERROR_HARDWARE;
    }

    rcc->PLLCFGR = (rcc->PLLCFGR & ~PLLCFGR_FIELDS) | (PLL_M << STM32F4_RCC_PLLCFGR_PLLM_SHIFT) |
                   (PLL_N << STM32F4_RCC_PLLCFGR_PLLN_SHIFT) |
                   ((PLL_P / 2u - 1u) << STM32F4_RCC_PLLCFGR_PLLP_SHIFT) |
                   STM32F4_RCC_PLLCFGR_PLLSRC_HSE | (PLL_Q << STM32F4_RCC_PLLCFGR_PLLQ_SHIFT);
    rcc->CR |= STM32F4_RCC_CR_PLLON;
    if (!stm32f4_wait_bits(&rcc->CR, STM32F4_RCC_CR_PLLRDY, STM32F4_RCC_CR_PLLRDY, PLL_POLLS)) {
        fall_back_to_hsi();
        return HAL_ERROR_HARDWARE;
    }

    /* The flash must be slow enough before the core gets fast; reading ACR back is how
     * RM0090 3.5.1 says to make sure the new latency is in force. */
    STM32F4_FLASH_IF->ACR = FLASH_WAIT_STATES | STM32F4_FLASH_ACR_PRFTEN | STM32F4_FLASH_ACR_ICEN |
                            STM32F4_FLASH_ACR_DCEN;
    if ((STM32F4_FLASH_IF->ACR & STM32F4_FLASH_ACR_LATENCY_MASK) != FLASH_WAIT_STATES) {
        fall_back_to_hsi();
        return HAL_ERROR_HARDWARE;
    }

    /* Bus dividers first, so that no bus runs above its limit for a moment after the
     * switch. */
    rcc->CFGR = (rcc->CFGR & ~CFGR_BUS_FIELDS) |
                (STM32F4_RCC_HPRE_DIV1 << STM32F4_RCC_CFGR_HPRE_SHIFT) |
                (STM32F4_RCC_PPRE_DIV4 << STM32F4_RCC_CFGR_PPRE1_SHIFT) |
                (STM32F4_RCC_PPRE_DIV2 << STM32F4_RCC_CFGR_PPRE2_SHIFT);
    rcc->CFGR = (rcc->CFGR & ~STM32F4_RCC_CFGR_SW_MASK) | STM32F4_RCC_CFGR_SW_PLL;
    if (!stm32f4_wait_bits(&rcc->CFGR, STM32F4_RCC_CFGR_SWS_MASK, STM32F4_RCC_CFGR_SWS_PLL,
                           SWITCH_POLLS)) {
        fall_back_to_hsi();
        return HAL_ERROR_HARDWARE;
    }
    return HAL_OK;
}

static void gpio_set_modes(stm32f4_gpio_t *port, uint32_t pins, uint32_t mode)
{
    uint32_t moder = port->MODER;
    uint32_t pupdr = port->PUPDR;
    for (uint32_t pin = 0; pin < 16u; pin++) {
        if ((pins & (1u << pin)) != 0u) {
            moder = (moder & ~(3u << (2u * pin))) | (mode << (2u * pin));
            pupdr &= ~(3u << (2u * pin));
        }
    }
    port->PUPDR = pupdr;
    port->MODER = moder;
}

static void gpio_set_alternate(stm32f4_gpio_t *port, uint32_t pin, uint32_t function)
{
    STM32F4_REG *afr = &port->AFR[pin / 8u];
    uint32_t shift = 4u * (pin % 8u);
    *afr = (*afr & ~(0xFu << shift)) | (function << shift);
}

static void pins_init(void)
{
    gpio_set_modes(STM32F4_GPIO(STM32F4_PORT_A), BOARD_ANALOG_PINS_A, STM32F4_GPIO_MODE_ANALOG);
    gpio_set_modes(STM32F4_GPIO(STM32F4_PORT_B), BOARD_ANALOG_PINS_B, STM32F4_GPIO_MODE_ANALOG);
    gpio_set_modes(STM32F4_GPIO(STM32F4_PORT_C), BOARD_ANALOG_PINS_C, STM32F4_GPIO_MODE_ANALOG);

    stm32f4_gpio_t *can = STM32F4_GPIO(BOARD_CAN_PORT);
    /* The function is selected before the mode so the pins never drive GPIO output. */
    gpio_set_alternate(can, BOARD_CAN_RX_PIN, BOARD_CAN_AF);
    gpio_set_alternate(can, BOARD_CAN_TX_PIN, BOARD_CAN_AF);
    can->OTYPER &= ~(1u << BOARD_CAN_TX_PIN);
    can->OSPEEDR = (can->OSPEEDR & ~(3u << (2u * BOARD_CAN_TX_PIN))) |
                   (STM32F4_GPIO_SPEED_FAST << (2u * BOARD_CAN_TX_PIN));
    gpio_set_modes(can, (1u << BOARD_CAN_RX_PIN) | (1u << BOARD_CAN_TX_PIN), STM32F4_GPIO_MODE_AF);
    /* Recessive while the transceiver is unpowered or absent: the controller can still
     * leave init mode (11 recessive bits) instead of reading a floating pin. */
    can->PUPDR = (can->PUPDR & ~(3u << (2u * BOARD_CAN_RX_PIN))) |
                 (STM32F4_GPIO_PULL_UP << (2u * BOARD_CAN_RX_PIN));

    /* Off before it becomes an output, so it does not flash at every reset. */
    stm32f4_gpio_t *led = STM32F4_GPIO(BOARD_FAULT_LED_PORT);
    hal_fault_led_set(false);
    led->OTYPER &= ~(1u << BOARD_FAULT_LED_PIN);
    led->OSPEEDR &= ~(3u << (2u * BOARD_FAULT_LED_PIN));
    gpio_set_modes(led, 1u << BOARD_FAULT_LED_PIN, STM32F4_GPIO_MODE_OUTPUT);
}

hal_status_t hal_board_init(void)
{
    /* PWR must be clocked before its voltage scaling is written. */
    enable_peripheral_clocks();
    hal_status_t status = clock_tree_init();
    pins_init();
    stm32f4_time_start();
    return status;
}

/* WFE, not WFI: a frame that completed between the loop's last look and this call must not
 * be slept through (see stm32f4_wfe). */
void hal_board_idle(void)
{
    stm32f4_wfe();
}

void hal_fault_led_set(bool on)
{
    /* BSRR sets (bits 0-15) or resets (16-31) without a read-modify-write that an
     * interrupt touching the same port could undo. */
    bool pin_high = BOARD_FAULT_LED_ACTIVE_LOW ? !on : on;
    STM32F4_GPIO(BOARD_FAULT_LED_PORT)->BSRR =
        pin_high ? (1u << BOARD_FAULT_LED_PIN) : (1u << (BOARD_FAULT_LED_PIN + 16u));
}

/* ---------------------------------------------------------------------------------------
 * Frequencies, read back from RCC */

uint32_t stm32f4_sysclk_hz(void)
{
    const stm32f4_rcc_t *rcc = STM32F4_RCC;
    uint32_t sws = rcc->CFGR & STM32F4_RCC_CFGR_SWS_MASK;
    if (sws == STM32F4_RCC_CFGR_SWS_HSE) {
        return STM32F4_HSE_HZ;
    }
    if (sws != STM32F4_RCC_CFGR_SWS_PLL) {
        return STM32F4_HSI_HZ;
    }
    uint32_t pllcfgr = rcc->PLLCFGR;
    uint64_t input =
        (pllcfgr & STM32F4_RCC_PLLCFGR_PLLSRC_HSE) != 0u ? STM32F4_HSE_HZ : STM32F4_HSI_HZ;
    uint32_t m = (pllcfgr & STM32F4_RCC_PLLCFGR_PLLM_MASK) >> STM32F4_RCC_PLLCFGR_PLLM_SHIFT;
    uint32_t n = (pllcfgr & STM32F4_RCC_PLLCFGR_PLLN_MASK) >> STM32F4_RCC_PLLCFGR_PLLN_SHIFT;
    uint32_t p =
        2u * (((pllcfgr & STM32F4_RCC_PLLCFGR_PLLP_MASK) >> STM32F4_RCC_PLLCFGR_PLLP_SHIFT) + 1u);
    if (m == 0u) {
        return STM32F4_HSI_HZ;
    }
    return (uint32_t)(input * n / m / p);
}

uint32_t stm32f4_hclk_hz(void)
{
    static const uint8_t shifts[8] = {1, 2, 3, 4, 6, 7, 8, 9};
    uint32_t hpre = (STM32F4_RCC->CFGR & STM32F4_RCC_CFGR_HPRE_MASK) >> STM32F4_RCC_CFGR_HPRE_SHIFT;
    uint32_t sysclk = stm32f4_sysclk_hz();
    return (hpre & 8u) != 0u ? sysclk >> shifts[hpre & 7u] : sysclk;
}

static uint32_t apb_shift(uint32_t ppre)
{
    return (ppre & 4u) != 0u ? (ppre & 3u) + 1u : 0u;
}

uint32_t stm32f4_pclk1_hz(void)
{
    uint32_t ppre =
        (STM32F4_RCC->CFGR & STM32F4_RCC_CFGR_PPRE1_MASK) >> STM32F4_RCC_CFGR_PPRE1_SHIFT;
    return stm32f4_hclk_hz() >> apb_shift(ppre);
}

uint32_t stm32f4_pclk2_hz(void)
{
    uint32_t ppre =
        (STM32F4_RCC->CFGR & STM32F4_RCC_CFGR_PPRE2_MASK) >> STM32F4_RCC_CFGR_PPRE2_SHIFT;
    return stm32f4_hclk_hz() >> apb_shift(ppre);
}

uint32_t stm32f4_apb1_timer_hz(void)
{
    uint32_t ppre =
        (STM32F4_RCC->CFGR & STM32F4_RCC_CFGR_PPRE1_MASK) >> STM32F4_RCC_CFGR_PPRE1_SHIFT;
    uint32_t pclk1 = stm32f4_pclk1_hz();
    return apb_shift(ppre) == 0u ? pclk1 : 2u * pclk1;
}
