/* What the STM32F4 drivers tell each other: the clock frequencies actually running (read
 * back from RCC, so they are right whether hal_board_init reached the PLL or stayed on the
 * HSI), the interrupt priorities, the handlers the vector table names. */
#ifndef ARMPOSE_STM32F4_BOARD_H
#define ARMPOSE_STM32F4_BOARD_H

#include <stdint.h>

/* clock.c */
uint32_t stm32f4_sysclk_hz(void);
uint32_t stm32f4_hclk_hz(void);
uint32_t stm32f4_pclk1_hz(void);
uint32_t stm32f4_pclk2_hz(void);
/* Timers on APB1 (TIM2-TIM5) run at PCLK1, or twice that when APB1 is divided. */
uint32_t stm32f4_apb1_timer_hz(void);

/* time.c: TIM5 free-running at 1 MHz from here on; hal_board_init calls it. */
void stm32f4_time_start(void);

/* sampling.c: frames dropped and the chain restarted after an ADC overrun (OVR) or a DMA
 * transfer error. Each also counts one lost frame in hal_sampling_overruns. */
uint32_t stm32f4_sampling_restarts(void);

/* Priorities (0 most urgent). CAN reception first: the hardware FIFO holds 3 frames, 141 us
 * of back-to-back minimum frames at 1 Mbit/s; then the sampling chain, whose frame handler
 * has half a frame period (500 us at 1 kHz) before the DMA overwrites the half it sums;
 * the TIM5 overflow and CAN error handlers can wait. */
#define STM32F4_PRIORITY_CAN_RX 1u
#define STM32F4_PRIORITY_SAMPLING 2u
#define STM32F4_PRIORITY_CAN_SCE 3u
#define STM32F4_PRIORITY_TIME 3u

/* Interrupt handlers (startup.c's vector table names them). */
void stm32f4_tim5_irq_handler(void);
void stm32f4_adc_irq_handler(void);
void stm32f4_dma2_stream0_irq_handler(void);
void stm32f4_can1_rx0_irq_handler(void);
void stm32f4_can1_sce_irq_handler(void);

#endif
