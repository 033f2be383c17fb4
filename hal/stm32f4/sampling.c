/* hal_sampling.h on the STM32F405: TIM2 -> ADC1 -> DMA2 stream 0 -> frames.
 *
 * TIM2 overflows frame_rate x oversample times a second; its update event is TRGO, which
 * starts one ADC1 scan of channels 0-13 (rising edge). DMA2 stream 0 channel 0 moves each
 * conversion into a circular buffer of two frames (2 x oversample x 14 halfwords); its
 * half-transfer and transfer-complete interrupts each mark one frame complete, which the
 * handler sums per channel while the DMA fills the other half.
 *
 * Timing. The ADC runs from PCLK2 with the smallest divider keeping it at or below 36 MHz:
 * 84 / 4 = 21 MHz. A conversion takes the sampling time plus 12 cycles, a scan 14 of them,
 * and it must end before the next trigger (a trigger during a scan is lost, and the
 * frames would then take longer than the timer says). The sampling time is the longest of
 * the eight settings for which 14 x (SMP + 12) + 4 cycles (trigger latency, datasheet
 * t_latr = 2 cycles, doubled) fit one trigger period; if even 3 cycles do not fit, start
 * refuses. At 1 kHz:
 *   N = 8:  125 us = 2625 cycles; 144 cycles: 14 x 156 = 2184 fit, 480 would not.
 *   N = 48: 20.8 us = 437 cycles;  15 cycles: 14 x 27 = 378 fit, 28 (560) would not.
 *   N = 60: 16.7 us = 350 cycles;   3 cycles: 14 x 15 = 210 fit, 15 (378) would not.
 * So longer sampling, which tolerates a higher source impedance (datasheet R_AIN: about
 * 12 kOhm at 15 cycles), wherever the rate leaves time for it; the board's N = 4 gets 144
 * cycles. The 3-cycle setting (N above 50 at 1 kHz) needs buffered sensor outputs or an
 * input capacitor large against the 4 pF sampling capacitor.
 *
 * The trigger period is an exact number of timer clocks or start refuses: at 84 MHz that is
 * frame_rate x oversample dividing 84,000,000 (at 1 kHz: N = 1-8, 10, 12, 14, 15, 16, 20,
 * 21, 24, 25, 28, 30, 32, 35, 40, 42, 48, 50, 56, 60). A rounded period would make the frames come
 * at another rate than the one asked for (at 1 kHz x 64 by 0.04 %), unseen downstream.
 *
 * Frames: the newest complete one waits for hal_sampling_take; completing another first
 * counts an overrun. An ADC overrun (OVR: a conversion not read before the next, e.g. the
 * DMA held off) or a DMA transfer error loses the sequence alignment: the chain is stopped,
 * the DMA re-armed at the start of the buffer, the ADC re-enabled and the timer restarted,
 * the partial frame dropped and counted (stm32f4_sampling_restarts, and one overrun). */
#include <stddef.h>

#include "hal_sampling.h"
#include "hal_time.h"
#include "stm32f4_board.h"
#include "stm32f4_cpu.h"
#include "stm32f4_regs.h"

#define SAMPLING_ASSERT(name, condition) typedef char sampling_assert_##name[(condition) ? 1 : -1]
SAMPLING_ASSERT(adc_smpr2, offsetof(stm32f4_adc_t, SMPR2) == 0x10);
SAMPLING_ASSERT(adc_sqr1, offsetof(stm32f4_adc_t, SQR1) == 0x2C);
SAMPLING_ASSERT(adc_sqr3, offsetof(stm32f4_adc_t, SQR3) == 0x34);
SAMPLING_ASSERT(adc_dr, offsetof(stm32f4_adc_t, DR) == 0x4C);
SAMPLING_ASSERT(adc_ccr, offsetof(stm32f4_adc_common_t, CCR) == 0x04);
SAMPLING_ASSERT(dma_lifcr, offsetof(stm32f4_dma_t, LIFCR) == 0x08);
SAMPLING_ASSERT(dma_s0, offsetof(stm32f4_dma_t, S) == 0x10);
SAMPLING_ASSERT(dma_stream, sizeof(stm32f4_dma_stream_t) == 0x18);
SAMPLING_ASSERT(dma_fcr, offsetof(stm32f4_dma_stream_t, FCR) == 0x14);
SAMPLING_ASSERT(buffer_fits_ndtr,
                2u * HAL_MAX_OVERSAMPLE * HAL_ADC_CHANNELS <= STM32F4_DMA_NDTR_MAX);

#define SCAN_CHANNELS HAL_ADC_CHANNELS
#define BUFFER_HALFWORDS (2u * HAL_MAX_OVERSAMPLE * SCAN_CHANNELS)
#define TRIGGER_MARGIN_CYCLES 4u
#define DMA_DISABLE_POLLS 10000u /* the stream stops after its current transfer */

/* ADC SMPx codes 0-7 in cycles. */
static const uint16_t sample_cycles[8] = {3, 15, 28, 56, 84, 112, 144, 480};

/* The DMA writes here: it must be in SRAM, not the CCM (which the DMA cannot reach); .bss
 * is SRAM (stm32f405.ld). */
static volatile uint16_t dma_buffer[BUFFER_HALFWORDS];

static uint32_t oversample; /* of the running chain */
static uint32_t sequence;   /* written by the handlers only */
static hal_adc_frame_t newest;
static volatile bool newest_untaken;
static volatile uint32_t overruns;
static volatile uint32_t restarts;

typedef struct {
    uint32_t timer_ticks;        /* per trigger */
    uint32_t adc_prescaler_code; /* ADCPRE */
    uint32_t smp_code;
} sampling_timing_t;

static bool choose_timing(uint32_t frame_rate_hz, uint32_t n, sampling_timing_t *timing)
{
    uint64_t timer_hz = stm32f4_apb1_timer_hz();
    uint64_t trigger_hz = (uint64_t)frame_rate_hz * n;
    if (trigger_hz == 0u || trigger_hz > timer_hz || timer_hz % trigger_hz != 0u) {
        return false;
    }
    uint64_t ticks = timer_hz / trigger_hz;

    uint32_t pclk2 = stm32f4_pclk2_hz();
    uint32_t code = 0;
    while (code < 3u && pclk2 / (2u * (code + 1u)) > STM32F4_ADC_MAX_HZ) {
        code++;
    }
    uint64_t adc_hz = pclk2 / (2u * (code + 1u));

    /* scan cycles / adc_hz <= ticks / timer_hz, without division. */
    for (uint32_t smp = 8u; smp-- > 0u;) {
        uint64_t scan =
            (uint64_t)SCAN_CHANNELS * (sample_cycles[smp] + STM32F4_ADC_CONVERSION_CYCLES) +
            TRIGGER_MARGIN_CYCLES;
        if (scan * timer_hz <= ticks * adc_hz) {
            timing->timer_ticks = (uint32_t)ticks;
            timing->adc_prescaler_code = code;
            timing->smp_code = smp;
            return true;
        }
    }
    return false;
}

/* Stops the stream, clears its flags and sets it up again at the start of the buffer. */
static bool dma_arm(void)
{
    stm32f4_dma_stream_t *stream = &STM32F4_DMA2->S[0];
    stream->CR &= ~STM32F4_DMA_CR_EN;
    if (!stm32f4_wait_bits(&stream->CR, STM32F4_DMA_CR_EN, 0u, DMA_DISABLE_POLLS)) {
        return false;
    }
    STM32F4_DMA2->LIFCR = STM32F4_DMA_S0_ALL;
    stream->PAR = stm32f4_bus_address(&STM32F4_ADC1->DR);
    stream->M0AR = stm32f4_bus_address(dma_buffer);
    stream->NDTR = 2u * oversample * SCAN_CHANNELS;
    stream->FCR &= ~(1u << 2); /* DMDIS = 0: direct mode, halfword in, halfword out */
    stream->CR = (0u << STM32F4_DMA_CR_CHSEL_SHIFT) | STM32F4_DMA_CR_PL_HIGH |
                 STM32F4_DMA_CR_MSIZE_16 | STM32F4_DMA_CR_PSIZE_16 | STM32F4_DMA_CR_MINC |
                 STM32F4_DMA_CR_CIRC | STM32F4_DMA_CR_DIR_P2M | STM32F4_DMA_CR_TCIE |
                 STM32F4_DMA_CR_HTIE | STM32F4_DMA_CR_TEIE;
    stream->CR |= STM32F4_DMA_CR_EN;
    return true;
}

static void timer_stop(void)
{
    STM32F4_TIM2->CR1 &= ~STM32F4_TIM_CR1_CEN;
}

/* The first trigger comes one period after this, no less than a scan (14 x 15 cycles,
 * 5.8 us even at the 36 MHz maximum): longer than the ADC's 3 us power-up (t_STAB). */
static void timer_run(void)
{
    STM32F4_TIM2->CNT = 0u;
    STM32F4_TIM2->CR1 |= STM32F4_TIM_CR1_CEN;
}

static void restart_chain(void)
{
    stm32f4_adc_t *adc = STM32F4_ADC1;
    timer_stop();
    /* ADON off resets the sequencer to the first channel. OVR is cleared at once: left
     * set, it would keep the interrupt pending if the DMA cannot be re-armed. */
    adc->CR2 &= ~(STM32F4_ADC_CR2_ADON | STM32F4_ADC_CR2_DMA);
    adc->SR = ~STM32F4_ADC_SR_OVR;
    restarts++;
    overruns++;
    if (!dma_arm()) {
        return; /* stays stopped: frames cease, the loop notices */
    }
    adc->CR2 |= STM32F4_ADC_CR2_DMA | STM32F4_ADC_CR2_ADON;
    timer_run();
}

static void complete_frame(uint32_t half)
{
    hal_adc_frame_t frame;
    const volatile uint16_t *p = &dma_buffer[half * oversample * SCAN_CHANNELS];
    for (uint32_t c = 0; c < SCAN_CHANNELS; c++) {
        frame.sums[c] = 0u;
    }
    for (uint32_t k = 0; k < oversample; k++) {
        for (uint32_t c = 0; c < SCAN_CHANNELS; c++) {
            frame.sums[c] += *p++;
        }
    }
    frame.sequence = ++sequence;
    frame.time_us = hal_time_us();
    if (newest_untaken) {
        overruns++;
    }
    newest = frame;
    newest_untaken = true;
}

void stm32f4_dma2_stream0_irq_handler(void)
{
    uint32_t flags = STM32F4_DMA2->LISR & STM32F4_DMA_S0_ALL;
    STM32F4_DMA2->LIFCR = flags;
    if ((flags & STM32F4_DMA_S0_TEIF) != 0u) {
        restart_chain();
        return;
    }
    bool half = (flags & STM32F4_DMA_S0_HTIF) != 0u;
    bool full = (flags & STM32F4_DMA_S0_TCIF) != 0u;
    if (half && full) {
        /* Late by a whole half: the one the DMA is writing now is overwritten already, the
         * other is the newer one. */
        uint32_t writing = STM32F4_DMA2->S[0].NDTR > oversample * SCAN_CHANNELS ? 0u : 1u;
        overruns++;
        complete_frame(1u - writing);
    } else if (half) {
        complete_frame(0u);
    } else if (full) {
        complete_frame(1u);
    }
}

void stm32f4_adc_irq_handler(void)
{
    /* The line is shared by ADC1-3; only ADC1 enables an interrupt. */
    if ((STM32F4_ADC1->SR & STM32F4_ADC_SR_OVR) != 0u) {
        restart_chain();
    }
}

void hal_sampling_stop(void)
{
    stm32f4_nvic_disable(STM32F4_IRQ_DMA2_STREAM0);
    stm32f4_nvic_disable(STM32F4_IRQ_ADC);
    timer_stop();
    STM32F4_ADC1->CR2 = 0u;
    STM32F4_DMA2->S[0].CR &= ~STM32F4_DMA_CR_EN;
    (void)stm32f4_wait_bits(&STM32F4_DMA2->S[0].CR, STM32F4_DMA_CR_EN, 0u, DMA_DISABLE_POLLS);
    STM32F4_DMA2->LIFCR = STM32F4_DMA_S0_ALL;
}

hal_status_t hal_sampling_start(uint32_t frame_rate_hz, uint32_t n)
{
    sampling_timing_t timing = {0u, 0u, 0u};
    if (frame_rate_hz == 0u || n == 0u || n > HAL_MAX_OVERSAMPLE ||
        !choose_timing(frame_rate_hz, n, &timing)) {
        return HAL_ERROR_ARGUMENT;
    }
    hal_sampling_stop();
    oversample = n;
    sequence = 0u;
    newest_untaken = false;
    overruns = 0u;
    restarts = 0u;

    /* The timer first, while the ADC is off: the update that loads its registers is also a
     * trigger output, which a powered ADC would take for a scan. */
    stm32f4_tim_t *tim = STM32F4_TIM2;
    tim->CR1 = STM32F4_TIM_CR1_URS;
    tim->PSC = 0u;
    tim->ARR = timing.timer_ticks - 1u;
    tim->EGR = STM32F4_TIM_EGR_UG;
    tim->CR2 = (tim->CR2 & ~STM32F4_TIM_CR2_MMS_MASK) | STM32F4_TIM_CR2_MMS_UPDATE;
    tim->SR = 0u;

    STM32F4_ADC_COMMON->CCR = (STM32F4_ADC_COMMON->CCR & ~STM32F4_ADC_CCR_ADCPRE_MASK) |
                              (timing.adc_prescaler_code << STM32F4_ADC_CCR_ADCPRE_SHIFT);
    stm32f4_adc_t *adc = STM32F4_ADC1;
    adc->CR1 = STM32F4_ADC_CR1_SCAN | STM32F4_ADC_CR1_OVRIE; /* RES 00: 12 bits */
    adc->CR2 = STM32F4_ADC_CR2_EXTEN_RISING | STM32F4_ADC_CR2_EXTSEL_TIM2_TRGO |
               STM32F4_ADC_CR2_DMA | STM32F4_ADC_CR2_DDS;
    uint32_t smpr1 = 0u;
    uint32_t smpr2 = 0u;
    for (uint32_t channel = 0; channel < SCAN_CHANNELS; channel++) {
        if (channel < 10u) {
            smpr2 |= timing.smp_code << (3u * channel);
        } else {
            smpr1 |= timing.smp_code << (3u * (channel - 10u));
        }
    }
    adc->SMPR1 = smpr1;
    adc->SMPR2 = smpr2;
    /* Rank r (0-based) converts channel r: SQ1-SQ6 in SQR3, SQ7-SQ12 in SQR2, SQ13-SQ14 in
     * SQR1 with the length. */
    uint32_t sqr[3] = {0u, 0u, 0u};
    for (uint32_t rank = 0; rank < SCAN_CHANNELS; rank++) {
        sqr[rank / 6u] |= rank << (5u * (rank % 6u));
    }
    adc->SQR3 = sqr[0];
    adc->SQR2 = sqr[1];
    adc->SQR1 = ((SCAN_CHANNELS - 1u) << STM32F4_ADC_SQR1_L_SHIFT) | sqr[2];
    adc->SR = 0u;

    if (!dma_arm()) {
        return HAL_ERROR_HARDWARE;
    }
    adc->CR2 |= STM32F4_ADC_CR2_ADON;
    stm32f4_nvic_enable(STM32F4_IRQ_DMA2_STREAM0, STM32F4_PRIORITY_SAMPLING);
    stm32f4_nvic_enable(STM32F4_IRQ_ADC, STM32F4_PRIORITY_SAMPLING);
    timer_run();
    return HAL_OK;
}

bool hal_sampling_take(hal_adc_frame_t *frame)
{
    if (frame == NULL) {
        return false;
    }
    uint32_t saved = stm32f4_irq_save();
    bool ready = newest_untaken;
    if (ready) {
        *frame = newest;
        newest_untaken = false;
    }
    stm32f4_irq_restore(saved);
    return ready;
}

uint32_t hal_sampling_overruns(void)
{
    return overruns;
}

uint32_t stm32f4_sampling_restarts(void)
{
    return restarts;
}
