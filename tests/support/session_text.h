/* Session text for the reader suites (test_session_reader.c, test_session_stream.c): the SI
 * mode's header and a row of it at time t, the ADC mode's header. */
#ifndef ARMPOSE_SESSION_TEXT_H
#define ARMPOSE_SESSION_TEXT_H

#define HEADER                                                                \
    "t,gyro_x,gyro_y,gyro_z,acc_a_x,acc_a_y,acc_a_z,acc_b_x,acc_b_y,acc_b_z," \
    "wrist_x,wrist_y,wrist_z,hand_q0,hand_q1,hand_q2,hand_q3"
#define ROW_AT(t) t ",0.1,0.2,0.3,1,2,9.81,1.5,2.5,9.5,0.27,0.01,-0.3,1,0,0,0"

/* The ADC mode's columns without the SI sensor ones. */
#define ADC_NAMES                                                                           \
    "adc_acc_a_x,adc_acc_a_y,adc_acc_a_z,adc_acc_a_x2,adc_acc_b_x,adc_acc_b_y,adc_acc_b_z," \
    "adc_acc_b_x2,adc_gyro_x,adc_gyro_y,adc_gyro_z,adc_gyro_ref_x,adc_gyro_ref_y,"          \
    "adc_gyro_ref_z"
#define ADC_HEADER "t,wrist_x,wrist_y,wrist_z,hand_q0,hand_q1,hand_q2,hand_q3," ADC_NAMES

#endif
