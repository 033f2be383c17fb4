/* hal/stm32f4/sampling.c against fake registers: the TIM2 -> ADC1 -> DMA2 configuration,
 * the sampling time chosen for the trigger period, frames summed from both halves of the
 * DMA buffer with the interrupt handlers driven by hand, overruns, and the restart after an
 * ADC overrun or a DMA error. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>

#include <cmocka.h>

#include "hal_board.h"
#include "hal_sampling.h"
#include "stm32f4_board.h"

#define CH HAL_ADC_CHANNELS

static int setup(void **state)
{
    (void)state;
    fake_stm32f4_reset();
    assert_int_equal(hal_board_init(), HAL_OK);
    return 0;
}

static volatile uint16_t *dma_buffer(void)
{
    volatile uint16_t *buffer = fake_stm32f4_pointer(fake_regs.dma2.S[0].M0AR);
    assert_non_null(buffer);
    return buffer;
}

/* Conversion k of channel c in half `half`: distinct in every position. */
static uint16_t sample(uint32_t half, uint32_t k, uint32_t c)
{
    return (uint16_t)(1000u * half + 64u * c + k);
}

static void fill_half(uint32_t half, uint32_t n)
{
    volatile uint16_t *buffer = dma_buffer();
    for (uint32_t k = 0; k < n; k++) {
        for (uint32_t c = 0; c < CH; c++) {
            buffer[(half * n + k) * CH + c] = sample(half, k, c);
        }
    }
}

/* The stream's interrupt with these flags pending; the handler must clear them. */
static void dma_interrupt(uint32_t flags)
{
    fake_regs.dma2.LISR = flags;
    fake_regs.dma2.LIFCR = 0u;
    stm32f4_dma2_stream0_irq_handler();
    assert_int_equal(fake_regs.dma2.LIFCR & flags, flags);
    fake_regs.dma2.LISR = 0u;
    assert_false(fake.irq_masked);
}

static void assert_frame(const hal_adc_frame_t *frame, uint32_t half, uint32_t n)
{
    for (uint32_t c = 0; c < CH; c++) {
        uint32_t expected = 0;
        for (uint32_t k = 0; k < n; k++) {
            expected += sample(half, k, c);
        }
        assert_int_equal(frame->sums[c], expected);
    }
}

static uint32_t smp_field(uint32_t channel)
{
    return channel < 10u ? (fake_regs.adc1.SMPR2 >> (3u * channel)) & 7u
                         : (fake_regs.adc1.SMPR1 >> (3u * (channel - 10u))) & 7u;
}

static void test_configuration_1khz_x8(void **state)
{
    (void)state;
    assert_int_equal(hal_sampling_start(1000u, 8u), HAL_OK);

    /* TIM2: 84 MHz / 8 kHz = 10500 clocks a trigger, TRGO on update, running. */
    assert_int_equal(fake_regs.tim2.PSC, 0u);
    assert_int_equal(fake_regs.tim2.ARR, 10499u);
    assert_int_equal(fake_regs.tim2.CR2 & STM32F4_TIM_CR2_MMS_MASK, STM32F4_TIM_CR2_MMS_UPDATE);
    assert_true(fake_regs.tim2.CR1 & STM32F4_TIM_CR1_CEN);

    /* ADC clock 84 / 4 = 21 MHz. */
    assert_int_equal(fake_regs.adc_common.CCR, 1u << 16);
    assert_int_equal(fake_regs.adc1.CR1, STM32F4_ADC_CR1_SCAN | STM32F4_ADC_CR1_OVRIE);
    /* EXTEN rising (01 at 28), EXTSEL 0110 TIM2 TRGO, DDS, DMA, ADON. */
    assert_int_equal(fake_regs.adc1.CR2, 0x16000301u);
    /* Ranks 1-14 = channels 0-13, length 14 (L = 13). */
    assert_int_equal(fake_regs.adc1.SQR3, 0u | 1u << 5 | 2u << 10 | 3u << 15 | 4u << 20 | 5u << 25);
    assert_int_equal(fake_regs.adc1.SQR2,
                     6u | 7u << 5 | 8u << 10 | 9u << 15 | 10u << 20 | 11u << 25);
    assert_int_equal(fake_regs.adc1.SQR1, 13u << 20 | 12u | 13u << 5);
    /* 125 us = 2625 ADC cycles: 144-cycle sampling (code 6), 14 x 156 = 2184 fit. */
    for (uint32_t c = 0; c < CH; c++) {
        assert_int_equal(smp_field(c), 6u);
    }
    assert_int_equal(fake_regs.adc1.SMPR1 >> 12, 0u); /* channels 14-18 left alone */

    /* DMA2 stream 0: channel 0, from ADC1_DR into the buffer, 2 frames x 8 x 14. */
    assert_ptr_equal(fake_stm32f4_pointer(fake_regs.dma2.S[0].PAR), &fake_regs.adc1.DR);
    assert_non_null(fake_stm32f4_pointer(fake_regs.dma2.S[0].M0AR));
    assert_int_equal(fake_regs.dma2.S[0].NDTR, 2u * 8u * CH);
    /* CHSEL 0, PL high, MSIZE/PSIZE 16, MINC, CIRC, P2M, TCIE, HTIE, TEIE, EN. */
    assert_int_equal(fake_regs.dma2.S[0].CR, 0x00022D1Du);
    assert_false(fake_regs.dma2.S[0].FCR & (1u << 2)); /* direct mode */
    assert_int_equal(fake_regs.dma2.LIFCR, STM32F4_DMA_S0_ALL);

    assert_int_equal(fake_regs.nvic.ISER[1] & (1u << (56 - 32)), 1u << (56 - 32));
    assert_int_equal(fake_regs.nvic.ISER[0] & (1u << 18), 1u << 18);
    assert_int_equal(fake_regs.nvic.IPR[56], STM32F4_PRIORITY_SAMPLING << 4);
}

static void test_sampling_time_follows_period(void **state)
{
    (void)state;
    /* 20.8 us = 437 cycles: 15 (14 x 27 = 378), not 28 (560). */
    assert_int_equal(hal_sampling_start(1000u, 48u), HAL_OK);
    assert_int_equal(smp_field(0), 1u);
    assert_int_equal(smp_field(13), 1u);
    assert_int_equal(fake_regs.tim2.ARR, 1749u);
    /* 16.7 us = 350 cycles: only 3 (210). */
    assert_int_equal(hal_sampling_start(1000u, 60u), HAL_OK);
    assert_int_equal(smp_field(0), 0u);
    assert_int_equal(fake_regs.dma2.S[0].NDTR, 2u * 60u * CH);
    /* One scan per frame at 1 kHz: the longest setting, 480 (14 x 492 = 6888 of 21000). */
    assert_int_equal(hal_sampling_start(1000u, 1u), HAL_OK);
    assert_int_equal(smp_field(7), 7u);
}

static void test_refused_combinations(void **state)
{
    (void)state;
    assert_int_equal(hal_sampling_start(1000u, 0u), HAL_ERROR_ARGUMENT);
    assert_int_equal(hal_sampling_start(1000u, HAL_MAX_OVERSAMPLE + 1u), HAL_ERROR_ARGUMENT);
    assert_int_equal(hal_sampling_start(0u, 8u), HAL_ERROR_ARGUMENT);
    /* 84 MHz / 64 kHz = 1312.5: no exact trigger period. */
    assert_int_equal(hal_sampling_start(1000u, 64u), HAL_ERROR_ARGUMENT);
    assert_int_equal(hal_sampling_start(1000u, 9u), HAL_ERROR_ARGUMENT);
    /* 600 kHz: 140 clocks = 35 ADC cycles, less than any 14-channel scan. */
    assert_int_equal(hal_sampling_start(10000u, 60u), HAL_ERROR_ARGUMENT);
    /* 100 kHz exactly: 840 clocks = 210 ADC cycles, just short of 3-cycle scan + margin. */
    assert_int_equal(hal_sampling_start(1000u * 100u, 1u), HAL_ERROR_ARGUMENT);
    assert_false(fake_regs.tim2.CR1 & STM32F4_TIM_CR1_CEN); /* nothing was started */
}

static void test_frames_from_both_halves(void **state)
{
    (void)state;
    const uint32_t n = 8u;
    assert_int_equal(hal_sampling_start(1000u, n), HAL_OK);
    hal_adc_frame_t frame;
    assert_false(hal_sampling_take(&frame));

    fill_half(0u, n);
    fake_regs.tim5.CNT = 1500u;
    dma_interrupt(STM32F4_DMA_S0_HTIF);
    assert_true(hal_sampling_take(&frame));
    assert_frame(&frame, 0u, n);
    assert_int_equal(frame.sequence, 1u);
    assert_int_equal(frame.time_us, 1500u);
    assert_false(hal_sampling_take(&frame)); /* taken once only */

    fill_half(1u, n);
    fake_regs.tim5.CNT = 2500u;
    dma_interrupt(STM32F4_DMA_S0_TCIF);
    assert_true(hal_sampling_take(&frame));
    assert_frame(&frame, 1u, n);
    assert_int_equal(frame.sequence, 2u);
    assert_int_equal(frame.time_us, 2500u);
    assert_int_equal(hal_sampling_overruns(), 0u);
}

static void test_full_scale_sums(void **state)
{
    (void)state;
    const uint32_t n = 60u;
    assert_int_equal(hal_sampling_start(1000u, n), HAL_OK);
    volatile uint16_t *buffer = dma_buffer();
    for (uint32_t i = 0; i < n * CH; i++) {
        buffer[n * CH + i] = 4095u;
    }
    dma_interrupt(STM32F4_DMA_S0_TCIF);
    hal_adc_frame_t frame;
    assert_true(hal_sampling_take(&frame));
    for (uint32_t c = 0; c < CH; c++) {
        assert_int_equal(frame.sums[c], 60u * 4095u);
    }
}

static void test_untaken_frame_counts_overrun(void **state)
{
    (void)state;
    const uint32_t n = 4u;
    assert_int_equal(hal_sampling_start(1000u, n), HAL_OK);
    fill_half(0u, n);
    fill_half(1u, n);
    dma_interrupt(STM32F4_DMA_S0_HTIF);
    dma_interrupt(STM32F4_DMA_S0_TCIF); /* the first was never taken */
    dma_interrupt(STM32F4_DMA_S0_HTIF);
    assert_int_equal(hal_sampling_overruns(), 2u);
    hal_adc_frame_t frame;
    assert_true(hal_sampling_take(&frame)); /* the newest */
    assert_int_equal(frame.sequence, 3u);
    assert_frame(&frame, 0u, n);
    dma_interrupt(STM32F4_DMA_S0_TCIF);
    assert_true(hal_sampling_take(&frame));
    assert_int_equal(hal_sampling_overruns(), 2u);
}

static void test_late_handler_takes_the_finished_half(void **state)
{
    (void)state;
    const uint32_t n = 4u;
    assert_int_equal(hal_sampling_start(1000u, n), HAL_OK);
    fill_half(0u, n);
    fill_half(1u, n);
    hal_adc_frame_t frame;
    /* Both halves done by the time the handler runs, the DMA back in the first half. */
    fake_regs.dma2.S[0].NDTR = 2u * n * CH - 3u;
    dma_interrupt(STM32F4_DMA_S0_HTIF | STM32F4_DMA_S0_TCIF);
    assert_true(hal_sampling_take(&frame));
    assert_frame(&frame, 1u, n);
    assert_int_equal(hal_sampling_overruns(), 1u);
    /* The DMA in the second half: the first is the newer. */
    fake_regs.dma2.S[0].NDTR = n * CH - 1u;
    dma_interrupt(STM32F4_DMA_S0_HTIF | STM32F4_DMA_S0_TCIF);
    assert_true(hal_sampling_take(&frame));
    assert_frame(&frame, 0u, n);
    assert_int_equal(hal_sampling_overruns(), 2u);
}

static void assert_restarted(uint32_t n)
{
    assert_true(fake_regs.tim2.CR1 & STM32F4_TIM_CR1_CEN);
    assert_int_equal(fake_regs.tim2.CNT, 0u);
    assert_int_equal(fake_regs.adc1.CR2 & (STM32F4_ADC_CR2_ADON | STM32F4_ADC_CR2_DMA),
                     STM32F4_ADC_CR2_ADON | STM32F4_ADC_CR2_DMA);
    assert_true(fake_regs.dma2.S[0].CR & STM32F4_DMA_CR_EN);
    assert_int_equal(fake_regs.dma2.S[0].NDTR, 2u * n * CH);
    assert_ptr_equal(fake_stm32f4_pointer(fake_regs.dma2.S[0].PAR), &fake_regs.adc1.DR);
}

static void test_adc_overrun_restarts(void **state)
{
    (void)state;
    const uint32_t n = 8u;
    assert_int_equal(hal_sampling_start(1000u, n), HAL_OK);
    fill_half(0u, n);
    dma_interrupt(STM32F4_DMA_S0_HTIF);

    /* The DMA fell behind mid-frame: DMA requests stop, the sequence alignment is gone. */
    fake_regs.dma2.S[0].NDTR = 57u;
    fake_regs.tim2.CNT = 99u;
    fake_regs.adc1.SR = STM32F4_ADC_SR_OVR | STM32F4_ADC_SR_EOC;
    stm32f4_adc_irq_handler();
    assert_false(fake_regs.adc1.SR & STM32F4_ADC_SR_OVR);
    assert_restarted(n);
    assert_int_equal(stm32f4_sampling_restarts(), 1u);
    assert_int_equal(hal_sampling_overruns(), 1u);

    /* The frame completed before is still there; the next one starts at the buffer's
     * start and continues the sequence. */
    hal_adc_frame_t frame;
    assert_true(hal_sampling_take(&frame));
    assert_int_equal(frame.sequence, 1u);
    fill_half(0u, n);
    dma_interrupt(STM32F4_DMA_S0_HTIF);
    assert_true(hal_sampling_take(&frame));
    assert_int_equal(frame.sequence, 2u);
    assert_frame(&frame, 0u, n);

    /* No OVR: nothing happens. */
    fake_regs.adc1.SR = STM32F4_ADC_SR_EOC;
    stm32f4_adc_irq_handler();
    assert_int_equal(stm32f4_sampling_restarts(), 1u);
}

static void test_dma_error_restarts(void **state)
{
    (void)state;
    const uint32_t n = 8u;
    assert_int_equal(hal_sampling_start(1000u, n), HAL_OK);
    fake_regs.dma2.S[0].NDTR = 10u;
    dma_interrupt(STM32F4_DMA_S0_TEIF | STM32F4_DMA_S0_TCIF);
    assert_restarted(n);
    assert_int_equal(stm32f4_sampling_restarts(), 1u);
    hal_adc_frame_t frame;
    assert_false(hal_sampling_take(&frame));
}

static void test_stop(void **state)
{
    (void)state;
    assert_int_equal(hal_sampling_start(1000u, 8u), HAL_OK);
    hal_sampling_stop();
    assert_false(fake_regs.tim2.CR1 & STM32F4_TIM_CR1_CEN);
    assert_false(fake_regs.adc1.CR2 & STM32F4_ADC_CR2_ADON);
    assert_false(fake_regs.dma2.S[0].CR & STM32F4_DMA_CR_EN);
    assert_true(fake_regs.nvic.ICER[1] & (1u << (56 - 32)));
    assert_true(fake_regs.nvic.ICER[0] & (1u << 18));
    /* Restarting clears the counts. */
    dma_interrupt(STM32F4_DMA_S0_HTIF);
    dma_interrupt(STM32F4_DMA_S0_TCIF);
    assert_int_equal(hal_sampling_start(1000u, 8u), HAL_OK);
    assert_int_equal(hal_sampling_overruns(), 0u);
    hal_adc_frame_t frame;
    assert_false(hal_sampling_take(&frame));
}

static void test_on_hsi_fallback(void **state)
{
    (void)state;
    fake_stm32f4_reset();
    fake.hse_dead = true;
    assert_int_equal(hal_board_init(), HAL_ERROR_HARDWARE);
    /* 16 MHz timer clock: 2000 clocks; ADC 16 / 2 = 8 MHz, 1000 cycles: 56 (14 x 68). */
    assert_int_equal(hal_sampling_start(1000u, 8u), HAL_OK);
    assert_int_equal(fake_regs.tim2.ARR, 1999u);
    assert_int_equal(fake_regs.adc_common.CCR, 0u);
    assert_int_equal(smp_field(0), 3u);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(test_configuration_1khz_x8, setup),
        cmocka_unit_test_setup(test_sampling_time_follows_period, setup),
        cmocka_unit_test_setup(test_refused_combinations, setup),
        cmocka_unit_test_setup(test_frames_from_both_halves, setup),
        cmocka_unit_test_setup(test_full_scale_sums, setup),
        cmocka_unit_test_setup(test_untaken_frame_counts_overrun, setup),
        cmocka_unit_test_setup(test_late_handler_takes_the_finished_half, setup),
        cmocka_unit_test_setup(test_adc_overrun_restarts, setup),
        cmocka_unit_test_setup(test_dma_error_restarts, setup),
        cmocka_unit_test_setup(test_stop, setup),
        cmocka_unit_test_setup(test_on_hsi_fallback, setup),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
