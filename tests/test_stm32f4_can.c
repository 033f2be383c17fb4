/* hal/stm32f4/can.c against fake registers: bit timing, filter banks, transmit mailboxes,
 * the receive FIFO drained into the ring by its interrupt handler, overrun accounting, and
 * bus-off counting. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>

#include <cmocka.h>

#include "hal_board.h"
#include "hal_can.h"
#include "stm32f4_board.h"
#include "stm32f4_cpu.h"

static const hal_can_filter_t accept_all = {0u, 0u};

static int setup(void **state)
{
    (void)state;
    fake_stm32f4_reset();
    assert_int_equal(hal_board_init(), HAL_OK);
    return 0;
}

static int setup_started(void **state)
{
    setup(state);
    assert_int_equal(hal_can_start(1000000u, &accept_all, 1u), HAL_OK);
    return 0;
}

static uint32_t btr(uint32_t brp, uint32_t bs1, uint32_t bs2)
{
    return (brp - 1u) | (bs1 - 1u) << 16 | (bs2 - 1u) << 20; /* SJW 1: field 0 */
}

static void test_1mbit_at_42mhz(void **state)
{
    (void)state;
    assert_int_equal(hal_can_start(1000000u, &accept_all, 1u), HAL_OK);
    /* 42 MHz / 3 = 14 MHz quanta; 1 + 11 + 2 = 14 a bit; sample at 12/14 = 85.7 %. */
    assert_int_equal(fake_regs.can1.BTR, 0x001A0002u);
    assert_int_equal(fake_regs.can1.BTR, btr(3u, 11u, 2u));
    /* Left init mode, out of sleep; ABOM, TXFP, RFLM, DBF. */
    assert_int_equal(fake_regs.can1.MCR, STM32F4_CAN_MCR_ABOM | STM32F4_CAN_MCR_TXFP |
                                             STM32F4_CAN_MCR_RFLM | STM32F4_CAN_MCR_DBF);
    assert_int_equal(fake_regs.can1.IER, STM32F4_CAN_IER_FMPIE0 | STM32F4_CAN_IER_FOVIE0 |
                                             STM32F4_CAN_IER_ERRIE | STM32F4_CAN_IER_EPVIE |
                                             STM32F4_CAN_IER_BOFIE);
    assert_int_equal(fake_regs.nvic.ISER[0] & (1u << 20 | 1u << 22), 1u << 20 | 1u << 22);
    assert_int_equal(fake_regs.nvic.IPR[20], STM32F4_PRIORITY_CAN_RX << 4);
}

static void test_other_rates(void **state)
{
    (void)state;
    assert_int_equal(hal_can_start(500000u, &accept_all, 1u), HAL_OK);
    assert_int_equal(fake_regs.can1.BTR, btr(6u, 11u, 2u));
    assert_int_equal(hal_can_start(250000u, &accept_all, 1u), HAL_OK);
    assert_int_equal(fake_regs.can1.BTR, btr(12u, 11u, 2u));
    /* 336 clocks: 21 x 16 quanta reach 14/16 = 87.5 % exactly. */
    assert_int_equal(hal_can_start(125000u, &accept_all, 1u), HAL_OK);
    assert_int_equal(fake_regs.can1.BTR, btr(21u, 13u, 2u));
    /* 42 MHz / 600 kbit/s = 70 = 5 x 14. */
    assert_int_equal(hal_can_start(600000u, &accept_all, 1u), HAL_OK);
    assert_int_equal(fake_regs.can1.BTR, btr(5u, 11u, 2u));
}

static void test_rejected_rates(void **state)
{
    (void)state;
    fake_regs.can1.BTR = 0x12345678u;
    assert_int_equal(hal_can_start(0u, &accept_all, 1u), HAL_ERROR_ARGUMENT);
    assert_int_equal(hal_can_start(2000000u, &accept_all, 1u), HAL_ERROR_ARGUMENT);
    /* Not a divisor of 42 MHz. */
    assert_int_equal(hal_can_start(800000u, &accept_all, 1u), HAL_ERROR_ARGUMENT);
    assert_int_equal(hal_can_start(333333u, &accept_all, 1u), HAL_ERROR_ARGUMENT);
    /* 1 kbit/s: 42000 clocks a bit need a prescaler above 1024 at every quantum count. */
    assert_int_equal(hal_can_start(1000u, &accept_all, 1u), HAL_ERROR_ARGUMENT);
    /* 42 MHz / 875 kbit/s = 48 = 2 x 24 = 3 x 16 = 4 x 12 = 6 x 8: fine. */
    assert_int_equal(hal_can_start(875000u, &accept_all, 1u), HAL_OK);
    assert_int_equal(fake_regs.can1.BTR, btr(3u, 13u, 2u));
}

static void test_1mbit_on_hsi(void **state)
{
    (void)state;
    fake_stm32f4_reset();
    fake.hse_dead = true;
    assert_int_equal(hal_board_init(), HAL_ERROR_HARDWARE);
    /* 16 MHz: 16 quanta, 14/16 = 87.5 % exactly. */
    assert_int_equal(hal_can_start(1000000u, &accept_all, 1u), HAL_OK);
    assert_int_equal(fake_regs.can1.BTR, btr(1u, 13u, 2u));
}

static void test_filter_banks(void **state)
{
    (void)state;
    const hal_can_filter_t filters[3] = {{0x123u, 0x7FFu}, {0x200u, 0x700u}, {0x7FFu, 0x0F0u}};
    fake_regs.can1.FA1R = 0x0FFFFFFFu; /* banks 14-27 belong to CAN2: kept */
    fake_regs.can1.FM1R = 0x0FFFFFFFu;
    fake_regs.can1.FFA1R = 0x0FFFFFFFu;
    assert_int_equal(hal_can_start(1000000u, filters, 3u), HAL_OK);
    assert_int_equal(fake_regs.can1.FMR, 0x2A1C0E00u); /* CAN2SB 14, FINIT left */
    assert_int_equal(fake_regs.can1.FA1R, 0x0FFFC007u);
    assert_int_equal(fake_regs.can1.FM1R, 0x0FFFC000u);       /* 0-13 mask mode */
    assert_int_equal(fake_regs.can1.FS1R & 0x3FFFu, 0x3FFFu); /* 32-bit */
    assert_int_equal(fake_regs.can1.FFA1R, 0x0FFFC000u);      /* FIFO 0 */
    /* Identifier in bits 21-31; mask also requires IDE = 0 (bit 2) and RTR = 0 (bit 1). */
    assert_int_equal(fake_regs.can1.FB[0].FR1, 0x24600000u);
    assert_int_equal(fake_regs.can1.FB[0].FR2, 0xFFE00006u);
    assert_int_equal(fake_regs.can1.FB[1].FR1, 0x40000000u);
    assert_int_equal(fake_regs.can1.FB[1].FR2, 0xE0000006u);
    assert_int_equal(fake_regs.can1.FB[2].FR1, 0xFFE00000u);
    assert_int_equal(fake_regs.can1.FB[2].FR2, 0x1E000006u);
}

static void test_filter_arguments(void **state)
{
    (void)state;
    hal_can_filter_t many[HAL_CAN_MAX_FILTERS + 1u];
    for (uint32_t i = 0; i <= HAL_CAN_MAX_FILTERS; i++) {
        many[i] = (hal_can_filter_t){i, 0x7FFu};
    }
    assert_int_equal(hal_can_start(1000000u, many, 0u), HAL_ERROR_ARGUMENT);
    assert_int_equal(hal_can_start(1000000u, NULL, 1u), HAL_ERROR_ARGUMENT);
    assert_int_equal(hal_can_start(1000000u, many, HAL_CAN_MAX_FILTERS + 1u), HAL_ERROR_ARGUMENT);
    const hal_can_filter_t wide_id = {0x800u, 0x7FFu};
    const hal_can_filter_t wide_mask = {0x1u, 0xFFFu};
    assert_int_equal(hal_can_start(1000000u, &wide_id, 1u), HAL_ERROR_ARGUMENT);
    assert_int_equal(hal_can_start(1000000u, &wide_mask, 1u), HAL_ERROR_ARGUMENT);
    assert_int_equal(hal_can_start(1000000u, many, HAL_CAN_MAX_FILTERS), HAL_OK);
    assert_int_equal(fake_regs.can1.FA1R, 0x3FFFu);
    assert_int_equal(fake_regs.can1.FB[13].FR1, 13u << 21);
}

static void test_init_mode_timeouts(void **state)
{
    (void)state;
    fake.can_mode_stuck = true; /* INAK never set */
    assert_int_equal(hal_can_start(1000000u, &accept_all, 1u), HAL_ERROR_HARDWARE);
    hal_can_frame_t frame = {0x10u, 0u, {0}};
    assert_int_equal(hal_can_transmit(&frame), HAL_ERROR_HARDWARE);
    /* Entered init mode but never left it: the bus never idle for 11 bits. */
    fake.can_mode_stuck = false;
    fake_regs.can1.MSR = STM32F4_CAN_MSR_INAK;
    fake_regs.can1.MCR = STM32F4_CAN_MCR_INRQ;
    stm32f4_poll_hook();
    fake.can_mode_stuck = true;
    assert_int_equal(hal_can_start(1000000u, &accept_all, 1u), HAL_ERROR_HARDWARE);
}

static void test_transmit_into_free_mailbox(void **state)
{
    (void)state;
    hal_can_frame_t frame = {0x321u, 5u, {1, 2, 3, 4, 5, 6, 7, 8}};
    assert_int_equal(hal_can_transmit(&frame), HAL_OK);
    assert_int_equal(fake_regs.can1.TX[0].TIR, 0x321u << 21 | STM32F4_CAN_ID_TXRQ);
    assert_int_equal(fake_regs.can1.TX[0].TDTR, 5u);
    assert_int_equal(fake_regs.can1.TX[0].TDLR, 0x04030201u);
    assert_int_equal(fake_regs.can1.TX[0].TDHR, 0x00000005u); /* beyond the DLC: zero */

    fake_regs.can1.TSR = STM32F4_CAN_TSR_TME0 << 2; /* only mailbox 2 empty */
    frame.id = 0x7FFu;
    frame.dlc = 8u;
    assert_int_equal(hal_can_transmit(&frame), HAL_OK);
    assert_int_equal(fake_regs.can1.TX[2].TIR, 0xFFE00001u);
    assert_int_equal(fake_regs.can1.TX[2].TDTR, 8u);
    assert_int_equal(fake_regs.can1.TX[2].TDHR, 0x08070605u);
    assert_int_equal(fake_regs.can1.TX[1].TIR, 0u);
}

static void test_transmit_busy_counted(void **state)
{
    (void)state;
    hal_can_frame_t frame = {0x100u, 1u, {0xAA}};
    fake_regs.can1.TSR = 0u; /* all three pending */
    uint32_t polls = fake.polls;
    assert_int_equal(hal_can_transmit(&frame), HAL_ERROR_BUSY);
    assert_int_equal(hal_can_transmit(&frame), HAL_ERROR_BUSY);
    assert_int_equal(fake.polls, polls); /* never waited */
    hal_can_status_t status;
    hal_can_get_status(&status);
    assert_int_equal(status.tx_busy, 2u);
    for (uint32_t i = 0; i < 3u; i++) {
        assert_int_equal(fake_regs.can1.TX[i].TIR, 0u);
    }
    fake_regs.can1.TSR = STM32F4_CAN_TSR_TME_ALL;
    assert_int_equal(hal_can_transmit(&frame), HAL_OK);
    hal_can_get_status(&status);
    assert_int_equal(status.tx_busy, 2u);
}

static void test_transmit_arguments(void **state)
{
    (void)state;
    hal_can_frame_t frame = {0x800u, 0u, {0}};
    assert_int_equal(hal_can_transmit(&frame), HAL_ERROR_ARGUMENT);
    frame.id = 1u;
    frame.dlc = 9u;
    assert_int_equal(hal_can_transmit(&frame), HAL_ERROR_ARGUMENT);
    assert_int_equal(hal_can_transmit(NULL), HAL_ERROR_ARGUMENT);
}

static void rx_interrupt(void)
{
    stm32f4_can1_rx0_irq_handler();
    fake_can_settle();
    assert_false(fake.irq_masked);
}

static void push_data_frame(uint32_t id, uint32_t dlc, uint32_t low, uint32_t high)
{
    fake_can_receive(id << 21, dlc, low, high);
}

static void test_receive_drains_fifo(void **state)
{
    (void)state;
    hal_can_frame_t frame;
    assert_false(hal_can_receive(&frame));
    push_data_frame(0x101u, 8u, 0x44332211u, 0x88776655u);
    push_data_frame(0x102u, 2u, 0x0000BBAAu, 0u);
    push_data_frame(0x103u, 12u, 0x01010101u, 0x02020202u); /* DLC 12 means 8 */
    rx_interrupt();
    assert_int_equal(fake.can_fifo_count, 0u);

    assert_true(hal_can_receive(&frame));
    assert_int_equal(frame.id, 0x101u);
    assert_int_equal(frame.dlc, 8u);
    const uint8_t first[8] = {0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77, 0x88};
    assert_memory_equal(frame.data, first, 8);
    assert_true(hal_can_receive(&frame));
    assert_int_equal(frame.id, 0x102u);
    assert_int_equal(frame.dlc, 2u);
    assert_int_equal(frame.data[0], 0xAAu);
    assert_int_equal(frame.data[1], 0xBBu);
    assert_true(hal_can_receive(&frame));
    assert_int_equal(frame.id, 0x103u);
    assert_int_equal(frame.dlc, 8u);
    assert_false(hal_can_receive(&frame));
    hal_can_status_t status;
    hal_can_get_status(&status);
    assert_int_equal(status.rx_overruns, 0u);
}

static void test_remote_and_extended_not_delivered(void **state)
{
    (void)state;
    fake_can_receive(0x111u << 21 | STM32F4_CAN_ID_RTR, 0u, 0u, 0u);
    fake_can_receive(0x12345u << 3 | STM32F4_CAN_ID_IDE, 8u, 0u, 0u);
    push_data_frame(0x113u, 1u, 0x5Au, 0u);
    rx_interrupt();
    hal_can_frame_t frame;
    assert_true(hal_can_receive(&frame));
    assert_int_equal(frame.id, 0x113u);
    assert_false(hal_can_receive(&frame));
}

static void test_fifo_overrun_counted(void **state)
{
    (void)state;
    for (uint32_t i = 0; i < 5u; i++) { /* the controller keeps 3, drops 2 */
        push_data_frame(0x200u + i, 0u, 0u, 0u);
    }
    assert_true(fake_regs.can1.RF0R & STM32F4_CAN_RF0R_FOVR);
    rx_interrupt();
    assert_false(fake_regs.can1.RF0R & STM32F4_CAN_RF0R_FOVR); /* cleared by the handler */
    hal_can_status_t status;
    hal_can_get_status(&status);
    /* One flag for however many it dropped. */
    assert_int_equal(status.rx_overruns, 1u);
    hal_can_frame_t frame;
    for (uint32_t i = 0; i < 3u; i++) {
        assert_true(hal_can_receive(&frame));
        assert_int_equal(frame.id, 0x200u + i);
    }
    assert_false(hal_can_receive(&frame));
    rx_interrupt(); /* nothing new: no count */
    hal_can_get_status(&status);
    assert_int_equal(status.rx_overruns, 1u);
}

static void test_ring_full_counted(void **state)
{
    (void)state;
    /* 40 frames arrive, 3 at a time, with nobody reading: the ring keeps 32. */
    uint32_t sent = 0u;
    while (sent < 40u) {
        for (uint32_t i = 0; i < 3u && sent < 40u; i++, sent++) {
            push_data_frame(sent, 1u, sent & 0xFFu, 0u);
        }
        rx_interrupt();
    }
    hal_can_status_t status;
    hal_can_get_status(&status);
    assert_int_equal(status.rx_overruns, 8u);
    hal_can_frame_t frame;
    for (uint32_t i = 0; i < 32u; i++) {
        assert_true(hal_can_receive(&frame));
        assert_int_equal(frame.id, i);
        assert_int_equal(frame.data[0], i);
    }
    assert_false(hal_can_receive(&frame));
    /* Room again: taken in, in order. */
    push_data_frame(0x555u, 0u, 0u, 0u);
    rx_interrupt();
    assert_true(hal_can_receive(&frame));
    assert_int_equal(frame.id, 0x555u);
}

static void error_interrupt(uint32_t esr)
{
    fake_regs.can1.ESR = esr;
    fake_regs.can1.MSR |= STM32F4_CAN_MSR_ERRI;
    stm32f4_can1_sce_irq_handler();
    assert_true(fake_regs.can1.MSR & STM32F4_CAN_MSR_ERRI); /* written 1: cleared */
    assert_false(fake.irq_masked);
}

static void test_bus_off_counting(void **state)
{
    (void)state;
    const uint32_t passive = STM32F4_CAN_ESR_EPVF | 130u << 16 | 5u << 24;
    const uint32_t off = STM32F4_CAN_ESR_BOFF | STM32F4_CAN_ESR_EPVF | 255u << 16;
    hal_can_status_t status;

    error_interrupt(passive);
    hal_can_get_status(&status);
    assert_int_equal(status.bus_off_events, 0u);
    assert_true(status.error_passive);
    assert_false(status.bus_off);
    assert_int_equal(status.tx_error_count, 130u);
    assert_int_equal(status.rx_error_count, 5u);

    error_interrupt(off);
    error_interrupt(off); /* the same bus-off, seen again */
    hal_can_get_status(&status);
    assert_int_equal(status.bus_off_events, 1u);
    assert_true(status.bus_off);
    assert_int_equal(status.tx_error_count, 255u);

    /* Recovered (ABOM), then error passive and bus-off again. */
    fake_regs.can1.ESR = 0u;
    error_interrupt(passive);
    error_interrupt(off);
    hal_can_get_status(&status);
    assert_int_equal(status.bus_off_events, 2u);

    /* Recovery seen by a status poll alone, then bus-off once more. */
    fake_regs.can1.ESR = 0u;
    hal_can_get_status(&status);
    assert_false(status.bus_off);
    error_interrupt(off);
    hal_can_get_status(&status);
    assert_int_equal(status.bus_off_events, 3u);

    /* A poll during bus-off without any interrupt counts too. */
    fake_regs.can1.ESR = 0u;
    hal_can_get_status(&status);
    fake_regs.can1.ESR = off;
    hal_can_get_status(&status);
    hal_can_get_status(&status);
    assert_int_equal(status.bus_off_events, 4u);
}

static void test_restart_clears_counts(void **state)
{
    (void)state;
    fake_regs.can1.TSR = 0u;
    hal_can_frame_t frame = {1u, 0u, {0}};
    assert_int_equal(hal_can_transmit(&frame), HAL_ERROR_BUSY);
    push_data_frame(1u, 0u, 0u, 0u);
    rx_interrupt();
    assert_int_equal(hal_can_start(1000000u, &accept_all, 1u), HAL_OK);
    hal_can_status_t status;
    hal_can_get_status(&status);
    assert_int_equal(status.tx_busy, 0u);
    assert_false(hal_can_receive(&frame));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(test_1mbit_at_42mhz, setup),
        cmocka_unit_test_setup(test_other_rates, setup),
        cmocka_unit_test_setup(test_rejected_rates, setup),
        cmocka_unit_test_setup(test_1mbit_on_hsi, setup),
        cmocka_unit_test_setup(test_filter_banks, setup),
        cmocka_unit_test_setup(test_filter_arguments, setup),
        cmocka_unit_test_setup(test_init_mode_timeouts, setup),
        cmocka_unit_test_setup(test_transmit_into_free_mailbox, setup_started),
        cmocka_unit_test_setup(test_transmit_busy_counted, setup_started),
        cmocka_unit_test_setup(test_transmit_arguments, setup_started),
        cmocka_unit_test_setup(test_receive_drains_fifo, setup_started),
        cmocka_unit_test_setup(test_remote_and_extended_not_delivered, setup_started),
        cmocka_unit_test_setup(test_fifo_overrun_counted, setup_started),
        cmocka_unit_test_setup(test_ring_full_counted, setup_started),
        cmocka_unit_test_setup(test_bus_off_counting, setup_started),
        cmocka_unit_test_setup(test_restart_clears_counts, setup_started),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
