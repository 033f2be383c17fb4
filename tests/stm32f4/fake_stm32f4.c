/* Fake STM32F4 peripherals: see fake_stm32f4.h. */
#include "fake_stm32f4.h"

#include <string.h>

#include "stm32f4_cpu.h"

fake_regs_t fake_regs;
fake_state_t fake;

#define BUS_SLOTS 16u
#define BUS_TOKEN_BASE 0x20000000u
#define BUS_TOKEN_STRIDE 0x00010000u

static const volatile void *bus_pointers[BUS_SLOTS];
static uint32_t bus_count;
static uint32_t flash_shadow[FAKE_CONFIG_WORDS];
/* The flash status flags as the interface set them: SR's error and EOP bits are
 * write-1-to-clear, which plain RAM cannot do by itself. */
static uint32_t flash_flags;
#define FLASH_W1C_FLAGS (STM32F4_FLASH_SR_ERRORS | STM32F4_FLASH_SR_EOP)

void fake_stm32f4_reset(void)
{
    memset(&fake_regs, 0, sizeof fake_regs);
    memset(&fake, 0, sizeof fake);
    bus_count = 0u;
    flash_flags = 0u;
    /* RM0090 reset values. */
    fake_regs.rcc.CR = 0x00000083u; /* HSION, HSIRDY, trim 16 */
    fake_regs.rcc.PLLCFGR = 0x24003010u;
    fake_regs.rcc.CSR = 0x0E000000u; /* BOR, PIN, POR flags */
    fake_regs.flash_if.CR = STM32F4_FLASH_CR_LOCK;
    fake_regs.pwr.CR = STM32F4_PWR_CR_VOS;
    fake_regs.gpio[0][0] = 0xA8000000u; /* PA13-15 debug port */
    fake_regs.gpio[0][3] = 0x64000000u;
    fake_regs.gpio[1][0] = 0x00000280u; /* PB3-4 debug port */
    fake_regs.gpio[1][3] = 0x00000100u;
    fake_regs.dma2.S[0].FCR = 0x00000021u;
    fake_regs.can1.MCR = 0x00010002u; /* SLEEP, DBF */
    fake_regs.can1.MSR = 0x00000C02u; /* SLAK */
    fake_regs.can1.TSR = 0x1C000000u; /* every mailbox empty */
    fake_regs.can1.FMR = 0x2A1C0E01u; /* FINIT, CAN2SB 14 */
    fake_regs.iwdg.RLR = 0xFFFu;
    fake_flash_fill(0xFFu);
}

void fake_flash_fill(uint8_t value)
{
    memset(fake_regs.config_flash, value, sizeof fake_regs.config_flash);
    memcpy(flash_shadow, fake_regs.config_flash, sizeof flash_shadow);
}

/* ---------------------------------------------------------------------------------------
 * The core (stm32f4_cpu.h with STM32F4_FAKE_CPU) */

uint32_t stm32f4_irq_save(void)
{
    uint32_t was = fake.irq_masked ? 1u : 0u;
    fake.irq_masked = true;
    return was;
}

void stm32f4_irq_restore(uint32_t saved)
{
    fake.irq_masked = saved != 0u;
}

void stm32f4_wfe(void)
{
    fake.wfe_calls++;
}

uint32_t stm32f4_bus_address(const volatile void *pointer)
{
    for (uint32_t i = 0; i < bus_count; i++) {
        if (bus_pointers[i] == pointer) {
            return BUS_TOKEN_BASE + i * BUS_TOKEN_STRIDE;
        }
    }
    if (bus_count == BUS_SLOTS) {
        return 0u;
    }
    bus_pointers[bus_count] = pointer;
    return BUS_TOKEN_BASE + bus_count++ * BUS_TOKEN_STRIDE;
}

volatile void *fake_stm32f4_pointer(uint32_t bus_address)
{
    uint32_t index = (bus_address - BUS_TOKEN_BASE) / BUS_TOKEN_STRIDE;
    if (bus_address < BUS_TOKEN_BASE || (bus_address - BUS_TOKEN_BASE) % BUS_TOKEN_STRIDE != 0u ||
        index >= bus_count) {
        return NULL;
    }
    /* The fake hands the driver's own pointer back; it was never const for the DMA. */
    return (volatile void *)(uintptr_t)bus_pointers[index];
}

/* ISER shows the lines enabled (set by enable, cleared by disable), ICER the lines ever
 * disabled. */
void stm32f4_nvic_enable(uint32_t irq, uint32_t priority)
{
    fake_regs.nvic.IPR[irq] = (uint8_t)(priority << (8u - STM32F4_NVIC_PRIO_BITS));
    fake_regs.nvic.ISER[irq / 32u] |= 1u << (irq % 32u);
}

void stm32f4_nvic_disable(uint32_t irq)
{
    fake_regs.nvic.ISER[irq / 32u] &= ~(1u << (irq % 32u));
    fake_regs.nvic.ICER[irq / 32u] |= 1u << (irq % 32u);
}

/* ---------------------------------------------------------------------------------------
 * The hardware's reactions */

static void set_bit_if(STM32F4_REG *reg, uint32_t bit, bool on)
{
    *reg = on ? (*reg | bit) : (*reg & ~bit);
}

static void rcc_react(void)
{
    stm32f4_rcc_t *rcc = &fake_regs.rcc;
    bool hse = (rcc->CR & STM32F4_RCC_CR_HSEON) != 0u && !fake.hse_dead;
    set_bit_if(&rcc->CR, STM32F4_RCC_CR_HSERDY, hse);
    bool pll_input = (rcc->PLLCFGR & STM32F4_RCC_PLLCFGR_PLLSRC_HSE) == 0u || hse;
    bool pll = (rcc->CR & STM32F4_RCC_CR_PLLON) != 0u && pll_input && !fake.pll_dead;
    set_bit_if(&rcc->CR, STM32F4_RCC_CR_PLLRDY, pll);
    uint32_t sw = rcc->CFGR & STM32F4_RCC_CFGR_SW_MASK;
    bool ready = sw == STM32F4_RCC_CFGR_SW_HSI || (sw == STM32F4_RCC_CFGR_SW_HSE && hse) ||
                 (sw == STM32F4_RCC_CFGR_SW_PLL && pll);
    if (ready && !fake.switch_dead) {
        rcc->CFGR = (rcc->CFGR & ~STM32F4_RCC_CFGR_SWS_MASK) | (sw << 2);
    }
}

static void flash_fill_sector(uint32_t sector)
{
    uint32_t words = STM32F4_CONFIG_SLOT_SIZE / 4u;
    uint32_t first = (sector - STM32F4_CONFIG_FIRST_SECTOR) * words;
    for (uint32_t i = first; i < first + words; i++) {
        fake_regs.config_flash[i] = 0xFFFFFFFFu;
    }
}

static void flash_apply_stuck_bits(void)
{
    if (fake.flash_stuck_zero_bits != 0u && fake.flash_stuck_word < FAKE_CONFIG_WORDS) {
        fake_regs.config_flash[fake.flash_stuck_word] &= ~fake.flash_stuck_zero_bits;
    }
}

static void flash_react(void)
{
    stm32f4_flash_if_t *flash = &fake_regs.flash_if;
    /* SR differing from what the interface last showed was written by the driver. */
    uint32_t written = flash->SR;
    if (written != flash_flags) {
        flash_flags &= ~(written & FLASH_W1C_FLAGS);
    }
    if (flash->KEYR == STM32F4_FLASH_KEY2) {
        flash->CR &= ~STM32F4_FLASH_CR_LOCK;
        flash->KEYR = 0u;
    }
    uint32_t cr = flash->CR;
    bool unlocked = (cr & STM32F4_FLASH_CR_LOCK) == 0u;
    bool x32 = (cr & STM32F4_FLASH_CR_PSIZE_MASK) == STM32F4_FLASH_CR_PSIZE_X32;
    if (unlocked && (cr & STM32F4_FLASH_CR_STRT) != 0u && (cr & STM32F4_FLASH_CR_SER) != 0u) {
        uint32_t sector = (cr & STM32F4_FLASH_CR_SNB_MASK) >> STM32F4_FLASH_CR_SNB_SHIFT;
        fake.erases[sector]++;
        if (sector >= STM32F4_CONFIG_FIRST_SECTOR && sector < STM32F4_CONFIG_FIRST_SECTOR + 2u) {
            flash_fill_sector(sector);
        }
        flash_apply_stuck_bits();
        flash->CR &= ~STM32F4_FLASH_CR_STRT;
        flash_flags |= STM32F4_FLASH_SR_EOP | fake.flash_error;
    }
    bool programming = unlocked && x32 && (cr & STM32F4_FLASH_CR_PG) != 0u;
    /* This runs on every poll of every driver, and on almost all of them the flash is as it
     * was: one comparison of the block, not a loop over its words (the CAN init-timeout
     * test alone polls 4,000,000 times). */
    bool changed = memcmp(fake_regs.config_flash, flash_shadow, sizeof flash_shadow) != 0;
    for (uint32_t i = 0; changed && i < FAKE_CONFIG_WORDS; i++) {
        uint32_t now = fake_regs.config_flash[i];
        if (now == flash_shadow[i]) {
            continue;
        }
        if (programming) {
            fake_regs.config_flash[i] = now & flash_shadow[i];
            fake.words_programmed++;
            flash_flags |= STM32F4_FLASH_SR_EOP | fake.flash_error;
        } else if ((cr & STM32F4_FLASH_CR_SER) == 0u) {
            fake_regs.config_flash[i] = flash_shadow[i];
            fake.flash_bad_writes++;
        }
    }
    if (programming) {
        flash_apply_stuck_bits();
        changed = true;
    }
    if (changed) {
        memcpy(flash_shadow, fake_regs.config_flash, sizeof flash_shadow);
    }
    flash->SR = flash_flags;
}

static void can_show_fifo(void)
{
    stm32f4_can_t *can = &fake_regs.can1;
    uint32_t flags = fake.can_rx_flags;
    if (fake.can_fifo_count == FAKE_CAN_FIFO_DEPTH) {
        flags |= STM32F4_CAN_RF0R_FULL;
    }
    can->RF0R = fake.can_fifo_count | flags;
    if (fake.can_fifo_count != 0u) {
        can->RX[0].RIR = fake.can_fifo[0].rir;
        can->RX[0].RDTR = fake.can_fifo[0].rdtr;
        can->RX[0].RDLR = fake.can_fifo[0].rdlr;
        can->RX[0].RDHR = fake.can_fifo[0].rdhr;
    }
}

static void can_react(void)
{
    stm32f4_can_t *can = &fake_regs.can1;
    if (!fake.can_mode_stuck) {
        bool init = (can->MCR & STM32F4_CAN_MCR_INRQ) != 0u;
        bool sleep = !init && (can->MCR & STM32F4_CAN_MCR_SLEEP) != 0u;
        set_bit_if(&can->MSR, STM32F4_CAN_MSR_INAK, init);
        set_bit_if(&can->MSR, STM32F4_CAN_MSR_SLAK, sleep);
    }
    if ((can->RF0R & STM32F4_CAN_RF0R_RFOM) != 0u) {
        if (fake.can_fifo_count != 0u) {
            memmove(&fake.can_fifo[0], &fake.can_fifo[1],
                    (fake.can_fifo_count - 1u) * sizeof fake.can_fifo[0]);
            fake.can_fifo_count--;
        }
        can_show_fifo();
    }
}

void fake_can_receive(uint32_t rir, uint32_t rdtr, uint32_t rdlr, uint32_t rdhr)
{
    if (fake.can_fifo_count == FAKE_CAN_FIFO_DEPTH) {
        fake.can_rx_flags |= STM32F4_CAN_RF0R_FOVR;
    } else {
        fake.can_fifo[fake.can_fifo_count++] = (fake_can_frame_t){rir, rdtr, rdlr, rdhr};
    }
    can_show_fifo();
}

void fake_can_settle(void)
{
    fake.can_rx_flags &= ~(fake_regs.can1.RF0R & (STM32F4_CAN_RF0R_FOVR | STM32F4_CAN_RF0R_FULL));
    can_show_fifo();
}

static void iwdg_react(void)
{
    if (!fake.iwdg_stuck) {
        fake_regs.iwdg.SR = 0u;
    }
}

void stm32f4_poll_hook(void)
{
    fake.polls++;
    rcc_react();
    flash_react();
    can_react();
    iwdg_react();
}
