/* The armpose board's pin assignment: the one place that says which pin does what.
 *
 * Analog inputs: ADC1 channels 0-13 are fixed by the silicon to PA0-PA7 (IN0-IN7), PB0-PB1
 * (IN8-IN9) and PC0-PC3 (IN10-IN13); the scan converts them in channel order, so frame sum
 * k is channel k (the front end's channel map says which sensor axis that is).
 *
 * CAN1: RX PB8, TX PB9, alternate function 9 (PA11/PA12, the other choice on every package,
 * are the USB pins). RX is pulled up, so that it reads recessive without a transceiver.
 *
 * Fault LED: PC13. PC13-PC15 are supplied through the backup domain's power switch, which
 * sinks 3 mA at most: the datasheet allows them 2 MHz into 30 pF and forbids sourcing
 * current from them. So the LED hangs from 3.3 V through its resistor into PC13 and is lit
 * by driving the pin low, at under 3 mA. */
#ifndef ARMPOSE_BOARD_PINS_H
#define ARMPOSE_BOARD_PINS_H

#include "stm32f4_regs.h"

/* One bit per pin of each port set to analog mode. */
#define BOARD_ANALOG_PINS_A 0x00FFu /* PA0-PA7: IN0-IN7 */
#define BOARD_ANALOG_PINS_B 0x0003u /* PB0-PB1: IN8-IN9 */
#define BOARD_ANALOG_PINS_C 0x000Fu /* PC0-PC3: IN10-IN13 */

#define BOARD_CAN_PORT STM32F4_PORT_B
#define BOARD_CAN_RX_PIN 8u
#define BOARD_CAN_TX_PIN 9u
#define BOARD_CAN_AF 9u

#define BOARD_FAULT_LED_PORT STM32F4_PORT_C
#define BOARD_FAULT_LED_PIN 13u
#define BOARD_FAULT_LED_ACTIVE_LOW 1

#endif
