/* hal_can.h on the STM32F405: bxCAN1, classic CAN with 11-bit identifiers.
 *
 * Bit timing from PCLK1 (42 MHz): a bit is BRP x (1 + BS1 + BS2) clocks, BS1 1-16, BS2
 * 1-8, BRP 1-1024. Of the splits that hit the bit rate exactly with 8-25 quanta (ISO
 * 11898-1) and BS2 >= 2 (the information processing time), the one whose sample point
 * (1 + BS1) / (1 + BS1 + BS2) is nearest 87.5 % (CiA 301), more quanta on a tie; SJW 1.
 * 1 Mbit/s: 42 clocks a bit = 2 x 21 = 3 x 14 = 6 x 7: 21 quanta get at best 17/21 = 81.0 %
 * (BS1 is at most 16), 14 quanta 12/14 = 85.7 % (BS1 11, BS2 2), 7 are below ISO's 8:
 * BRP 3, BS1 11, BS2 2, sample point 85.7 %. Rates the clock cannot divide exactly are
 * refused rather than approximated.
 *
 * Reception: filter banks 0-13 (CAN2 starts at 14), 32-bit mask mode into FIFO 0; a bank
 * matches the identifier under the mask and requires IDE = 0 and RTR = 0, so extended and
 * remote frames never reach the FIFO. The FIFO 0 interrupt drains the 3-frame hardware
 * FIFO into a 32-frame ring that hal_can_receive reads, so frames arriving between two 1 kHz
 * polls are not lost; frames the controller dropped (FOVR0: FIFO full; RFLM keeps the
 * older frames; one count per flag, since it does not say how many) and each frame the full
 * ring cannot take count in rx_overruns. A DLC above 8 (legal, means 8) is delivered as 8.
 *
 * Transmission: into any empty mailbox, TXFP sending them in the order requested; with
 * all three full the call fails at once (HAL_ERROR_BUSY, counted).
 *
 * Bus-off: ABOM leaves it by itself after 128 x 11 recessive bits. An event is counted on
 * the way into bus-off. The error interrupt fires when the controller becomes error
 * passive and when it goes bus-off (and hal_can_get_status looks too): seen bus-off and not
 * latched, count and latch; seen not bus-off, unlatch. Since every return to bus-off after
 * a recovery passes through error passive (TEC 128 before 256), each one is seen. */
#include <stddef.h>

#include "hal_can.h"
#include "stm32f4_board.h"
#include "stm32f4_cpu.h"
#include "stm32f4_regs.h"

#define CAN_ASSERT(name, condition) typedef char can_assert_##name[(condition) ? 1 : -1]
CAN_ASSERT(btr, offsetof(stm32f4_can_t, BTR) == 0x01C);
CAN_ASSERT(tx, offsetof(stm32f4_can_t, TX) == 0x180);
CAN_ASSERT(rx, offsetof(stm32f4_can_t, RX) == 0x1B0);
CAN_ASSERT(fmr, offsetof(stm32f4_can_t, FMR) == 0x200);
CAN_ASSERT(fs1r, offsetof(stm32f4_can_t, FS1R) == 0x20C);
CAN_ASSERT(ffa1r, offsetof(stm32f4_can_t, FFA1R) == 0x214);
CAN_ASSERT(fa1r, offsetof(stm32f4_can_t, FA1R) == 0x21C);
CAN_ASSERT(fb, offsetof(stm32f4_can_t, FB) == 0x240);
CAN_ASSERT(end, sizeof(stm32f4_can_t) == 0x320);

#define MAX_BITRATE 1000000u
#define MIN_QUANTA 8u
#define MAX_QUANTA 25u
#define MAX_BS1 16u
#define MAX_BS2 8u
#define MIN_BS2 2u
#define MAX_BRP 1024u
#define CAN1_BANKS ((1u << HAL_CAN_MAX_FILTERS) - 1u)
#define RX_RING_SIZE 32u /* a power of two: the indices run free */
#define RX_DRAIN_MAX 6u  /* the FIFO's 3, and as many arriving meanwhile */
/* Init mode is entered within a bit and left after 11 recessive bits: 11 us at 1 Mbit/s,
 * 11 ms at the slowest rate this allows (1 kbit/s); a poll is at least ~6 ns. */
#define MODE_POLLS 4000000u
#define RELEASE_POLLS 100u

typedef struct {
    uint32_t brp;
    uint32_t bs1;
    uint32_t bs2;
} can_timing_t;

static hal_can_frame_t rx_ring[RX_RING_SIZE];
static volatile uint32_t rx_head; /* written by the interrupt handler only */
static volatile uint32_t rx_tail; /* written by hal_can_receive only */
static volatile uint32_t rx_overruns;
static volatile uint32_t tx_busy;
static volatile uint32_t bus_off_events;
static volatile bool bus_off_latched;
static bool started;

static uint32_t distance(uint32_t a, uint32_t b)
{
    return a > b ? a - b : b - a;
}

static bool choose_timing(uint32_t clock_hz, uint32_t bitrate, can_timing_t *timing)
{
    if (bitrate == 0u || bitrate > MAX_BITRATE || clock_hz % bitrate != 0u) {
        return false;
    }
    uint32_t clocks_per_bit = clock_hz / bitrate;
    bool found = false;
    uint32_t best_error = 0u; /* |8 (1 + BS1) - 7 quanta| / (8 quanta), as a fraction */
    uint32_t best_quanta = 1u;
    for (uint32_t quanta = MAX_QUANTA; quanta >= MIN_QUANTA; quanta--) {
        if (clocks_per_bit % quanta != 0u || clocks_per_bit / quanta > MAX_BRP) {
            continue;
        }
        uint32_t bs2 = (quanta + 4u) / 8u; /* nearest to 12.5 % of the bit */
        if (bs2 < MIN_BS2) {
            bs2 = MIN_BS2;
        }
        uint32_t bs1 = quanta - 1u - bs2;
        if (bs1 > MAX_BS1) {
            bs1 = MAX_BS1;
            bs2 = quanta - 1u - bs1;
        }
        if (bs2 > MAX_BS2) {
            continue;
        }
        uint32_t error = distance(8u * (1u + bs1), 7u * quanta);
        /* error / quanta < best_error / best_quanta */
        if (!found || error * best_quanta < best_error * quanta) {
            found = true;
            best_error = error;
            best_quanta = quanta;
            timing->brp = clocks_per_bit / quanta;
            timing->bs1 = bs1;
            timing->bs2 = bs2;
        }
    }
    return found;
}

static void configure_filters(const hal_can_filter_t *filters, uint32_t count)
{
    stm32f4_can_t *can = STM32F4_CAN1;
    can->FMR = (can->FMR & ~STM32F4_CAN_FMR_CAN2SB_MASK) |
               (HAL_CAN_MAX_FILTERS << STM32F4_CAN_FMR_CAN2SB_SHIFT) | STM32F4_CAN_FMR_FINIT;
    can->FA1R &= ~CAN1_BANKS;
    can->FM1R &= ~CAN1_BANKS;  /* mask mode */
    can->FS1R |= CAN1_BANKS;   /* one 32-bit filter per bank */
    can->FFA1R &= ~CAN1_BANKS; /* FIFO 0 */
    uint32_t used = 0u;
    for (uint32_t i = 0; i < count; i++) {
        can->FB[i].FR1 = filters[i].id << STM32F4_CAN_ID_STID_SHIFT;
        can->FB[i].FR2 = (filters[i].mask << STM32F4_CAN_ID_STID_SHIFT) | STM32F4_CAN_ID_IDE |
                         STM32F4_CAN_ID_RTR;
        used |= 1u << i;
    }
    can->FA1R |= used;
    can->FMR &= ~STM32F4_CAN_FMR_FINIT;
}

/* Under masked interrupts: called from the error handler and from hal_can_get_status. */
static void track_bus_off(uint32_t esr)
{
    if ((esr & STM32F4_CAN_ESR_BOFF) != 0u) {
        if (!bus_off_latched) {
            bus_off_latched = true;
            bus_off_events++;
        }
    } else {
        bus_off_latched = false;
    }
}

hal_status_t hal_can_start(uint32_t bitrate, const hal_can_filter_t *filters, uint32_t filter_count)
{
    can_timing_t timing = {0u, 0u, 0u};
    if (filters == NULL || filter_count == 0u || filter_count > HAL_CAN_MAX_FILTERS) {
        return HAL_ERROR_ARGUMENT;
    }
    for (uint32_t i = 0; i < filter_count; i++) {
        if (filters[i].id > HAL_CAN_STANDARD_ID_MASK ||
            filters[i].mask > HAL_CAN_STANDARD_ID_MASK) {
            return HAL_ERROR_ARGUMENT;
        }
    }
    if (!choose_timing(stm32f4_pclk1_hz(), bitrate, &timing)) {
        return HAL_ERROR_ARGUMENT;
    }

    stm32f4_nvic_disable(STM32F4_IRQ_CAN1_RX0);
    stm32f4_nvic_disable(STM32F4_IRQ_CAN1_SCE);
    started = false;
    stm32f4_can_t *can = STM32F4_CAN1;
    can->MCR = (can->MCR & ~STM32F4_CAN_MCR_SLEEP) | STM32F4_CAN_MCR_INRQ;
    if (!stm32f4_wait_bits(&can->MSR, STM32F4_CAN_MSR_INAK | STM32F4_CAN_MSR_SLAK,
                           STM32F4_CAN_MSR_INAK, MODE_POLLS)) {
        return HAL_ERROR_HARDWARE;
    }
    /* DBF: a debugger halting the core freezes the controller too. */
    can->MCR = STM32F4_CAN_MCR_INRQ | STM32F4_CAN_MCR_ABOM | STM32F4_CAN_MCR_TXFP |
               STM32F4_CAN_MCR_RFLM | STM32F4_CAN_MCR_DBF;
    can->BTR = ((timing.brp - 1u) << STM32F4_CAN_BTR_BRP_SHIFT) |
               ((timing.bs1 - 1u) << STM32F4_CAN_BTR_TS1_SHIFT) |
               ((timing.bs2 - 1u) << STM32F4_CAN_BTR_TS2_SHIFT) | (0u << STM32F4_CAN_BTR_SJW_SHIFT);
    configure_filters(filters, filter_count);

    rx_head = 0u;
    rx_tail = 0u;
    rx_overruns = 0u;
    tx_busy = 0u;
    bus_off_events = 0u;
    bus_off_latched = false;
    can->RF0R = STM32F4_CAN_RF0R_FOVR | STM32F4_CAN_RF0R_FULL;
    can->IER = STM32F4_CAN_IER_FMPIE0 | STM32F4_CAN_IER_FOVIE0 | STM32F4_CAN_IER_ERRIE |
               STM32F4_CAN_IER_EPVIE | STM32F4_CAN_IER_BOFIE;
    stm32f4_nvic_enable(STM32F4_IRQ_CAN1_RX0, STM32F4_PRIORITY_CAN_RX);
    stm32f4_nvic_enable(STM32F4_IRQ_CAN1_SCE, STM32F4_PRIORITY_CAN_SCE);

    can->MCR &= ~STM32F4_CAN_MCR_INRQ;
    if (!stm32f4_wait_bits(&can->MSR, STM32F4_CAN_MSR_INAK, 0u, MODE_POLLS)) {
        /* The bus never went recessive for 11 bits: RX stuck dominant, no transceiver. */
        return HAL_ERROR_HARDWARE;
    }
    started = true;
    return HAL_OK;
}

hal_status_t hal_can_transmit(const hal_can_frame_t *frame)
{
    if (frame == NULL || frame->id > HAL_CAN_STANDARD_ID_MASK || frame->dlc > HAL_CAN_MAX_DLC) {
        return HAL_ERROR_ARGUMENT;
    }
    if (!started) {
        return HAL_ERROR_HARDWARE;
    }
    stm32f4_can_t *can = STM32F4_CAN1;
    uint32_t empty = can->TSR & STM32F4_CAN_TSR_TME_ALL;
    if (empty == 0u) {
        tx_busy++;
        return HAL_ERROR_BUSY;
    }
    uint32_t box = 0u;
    while ((empty & (STM32F4_CAN_TSR_TME0 << box)) == 0u) {
        box++;
    }
    uint8_t bytes[HAL_CAN_MAX_DLC] = {0};
    for (uint32_t i = 0; i < frame->dlc; i++) {
        bytes[i] = frame->data[i];
    }
    stm32f4_can_tx_mailbox_t *mailbox = &can->TX[box];
    mailbox->TIR = frame->id << STM32F4_CAN_ID_STID_SHIFT;
    mailbox->TDTR = frame->dlc;
    mailbox->TDLR = (uint32_t)bytes[0] | ((uint32_t)bytes[1] << 8) | ((uint32_t)bytes[2] << 16) |
                    ((uint32_t)bytes[3] << 24);
    mailbox->TDHR = (uint32_t)bytes[4] | ((uint32_t)bytes[5] << 8) | ((uint32_t)bytes[6] << 16) |
                    ((uint32_t)bytes[7] << 24);
    mailbox->TIR |= STM32F4_CAN_ID_TXRQ;
    return HAL_OK;
}

void stm32f4_can1_rx0_irq_handler(void)
{
    stm32f4_can_t *can = STM32F4_CAN1;
    for (uint32_t n = 0; n < RX_DRAIN_MAX && (can->RF0R & STM32F4_CAN_RF0R_FMP_MASK) != 0u; n++) {
        const stm32f4_can_rx_mailbox_t *mailbox = &can->RX[0];
        uint32_t rir = mailbox->RIR;
        uint32_t rdtr = mailbox->RDTR;
        uint32_t low = mailbox->RDLR;
        uint32_t high = mailbox->RDHR;
        /* RFOM is cleared by the controller once the next frame (if any) is in the output
         * mailbox; FMP is not up to date before. */
        can->RF0R = STM32F4_CAN_RF0R_RFOM;
        (void)stm32f4_wait_bits(&can->RF0R, STM32F4_CAN_RF0R_RFOM, 0u, RELEASE_POLLS);

        if ((rir & (STM32F4_CAN_ID_IDE | STM32F4_CAN_ID_RTR)) != 0u) {
            continue; /* the filters let none through; never deliver one */
        }
        if (rx_head - rx_tail >= RX_RING_SIZE) {
            rx_overruns++;
            continue;
        }
        hal_can_frame_t *frame = &rx_ring[rx_head % RX_RING_SIZE];
        uint32_t dlc = rdtr & STM32F4_CAN_DTR_DLC_MASK;
        frame->id = rir >> STM32F4_CAN_ID_STID_SHIFT;
        frame->dlc = (uint8_t)(dlc > HAL_CAN_MAX_DLC ? HAL_CAN_MAX_DLC : dlc);
        for (uint32_t i = 0; i < 4u; i++) {
            frame->data[i] = (uint8_t)(low >> (8u * i));
            frame->data[4u + i] = (uint8_t)(high >> (8u * i));
        }
        rx_head++;
    }
    uint32_t flags = can->RF0R & (STM32F4_CAN_RF0R_FOVR | STM32F4_CAN_RF0R_FULL);
    if ((flags & STM32F4_CAN_RF0R_FOVR) != 0u) {
        rx_overruns++;
    }
    if (flags != 0u) {
        can->RF0R = flags;
    }
}

void stm32f4_can1_sce_irq_handler(void)
{
    STM32F4_CAN1->MSR = STM32F4_CAN_MSR_ERRI;
    uint32_t saved = stm32f4_irq_save();
    track_bus_off(STM32F4_CAN1->ESR);
    stm32f4_irq_restore(saved);
}

bool hal_can_receive(hal_can_frame_t *frame)
{
    if (frame == NULL) {
        return false;
    }
    uint32_t saved = stm32f4_irq_save();
    bool available = rx_head != rx_tail;
    if (available) {
        *frame = rx_ring[rx_tail % RX_RING_SIZE];
        rx_tail++;
    }
    stm32f4_irq_restore(saved);
    return available;
}

void hal_can_get_status(hal_can_status_t *status)
{
    if (status == NULL) {
        return;
    }
    uint32_t saved = stm32f4_irq_save();
    uint32_t esr = STM32F4_CAN1->ESR;
    track_bus_off(esr);
    status->rx_overruns = rx_overruns;
    status->tx_busy = tx_busy;
    status->bus_off_events = bus_off_events;
    stm32f4_irq_restore(saved);
    status->tx_error_count = (uint8_t)(esr >> STM32F4_CAN_ESR_TEC_SHIFT);
    status->rx_error_count = (uint8_t)(esr >> STM32F4_CAN_ESR_REC_SHIFT);
    status->error_passive = (esr & STM32F4_CAN_ESR_EPVF) != 0u;
    status->bus_off = (esr & STM32F4_CAN_ESR_BOFF) != 0u;
}
