/* can-codec-tool: the C side of tests/python/test_can_codec.py, which holds the generated
 * C codec and the hand-written layer of firmware/can/ to what cantools (Python) makes of
 * the same DBC. One command per stdin line, one answer per stdout line:
 *
 *   encode MESSAGE SIGNAL=VALUE ...   -> frame ID DATA | error ...
 *       physical values through the generated encoders; unnamed signals 0; Crc is sealed.
 *       A value outside its signal's physical range is refused: error out_of_range SIGNAL.
 *   decode ID DATA                    -> message MESSAGE SIGNAL=VALUE[!] ... | reject REASON
 *       DLC and CRC checked (no counter history), every signal decoded; "!" marks a raw
 *       value the generated range check refuses.
 *   link ID DATA                      -> reject REASON | pending | pose ... | config ...
 *       through the receiving links, whose counter and pairing state lasts until
 *       link-reset; " orphan" is appended when a waiting hand pose half was dropped.
 *   posture counter=C qs=W,X,Y,Z qw=W,X,Y,Z theta=T1,...,T7 flags=F state=S
 *   status counter=C bias=X,Y,Z rejected_can=N rejected_samples=N lost_adc=N
 *          incomplete=N frontend=N stale=B pose_fault=B flash=B error_passive=B bus_off=B
 *   response op=N param=N result=N value=V counter=C
 *   calibration-status state=N verdict=N reasons=N collected=S target=N counter=C
 *   calibration-page page=P values=V0,..,V18 sd=S0,..,S18 samples=N windows=N
 *                    iterations=N residual=R counter=C
 *                                     -> frames CHANGED ID DATA [ID DATA ...]
 *       through the publishing encoders (radians in, as the application has them).
 *
 * ID is hexadecimal, DATA 0..8 bytes as hex digits (its length is the DLC). */
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "generated/armpose_can.h"
#include "can_frame_guard.h"
#include "calibration_link.h"
#include "can_publish.h"
#include "config_link.h"
#include "hand_pose_link.h"
#include "number_text.h"

#define LINE_MAX_CHARS 1024

typedef struct {
    const char *name;
    void (*set)(void *message, float value);
    float (*get)(const void *message);
    bool (*raw_in_range)(const void *message);
    bool (*phys_in_range)(float value);
} signal_codec_t;

typedef struct {
    const char *name;
    uint32_t id;
    const signal_codec_t *signals;
    size_t signal_count;
    int (*pack)(uint8_t *dst, const void *message);
    int (*unpack)(void *message, const uint8_t *src);
} message_codec_t;

/* Every signal of every message: X(message, field, "DbcName"). */
#define CONFIG_REQUEST_SIGNALS(X)                  \
    X(config_request, operation, "Operation")      \
    X(config_request, parameter_id, "ParameterId") \
    X(config_request, value, "Value")              \
    X(config_request, counter, "Counter")          \
    X(config_request, crc, "Crc")
#define CONFIG_RESPONSE_SIGNALS(X)                  \
    X(config_response, operation, "Operation")      \
    X(config_response, result, "Result")            \
    X(config_response, parameter_id, "ParameterId") \
    X(config_response, value, "Value")              \
    X(config_response, counter, "Counter")          \
    X(config_response, crc, "Crc")
#define HAND_POSE_WRIST_SIGNALS(X)         \
    X(hand_pose_wrist, wrist_x, "WristX")  \
    X(hand_pose_wrist, wrist_y, "WristY")  \
    X(hand_pose_wrist, wrist_z, "WristZ")  \
    X(hand_pose_wrist, counter, "Counter") \
    X(hand_pose_wrist, crc, "Crc")
#define HAND_POSE_ORIENTATION_SIGNALS(X)         \
    X(hand_pose_orientation, hand_q1, "HandQ1")  \
    X(hand_pose_orientation, hand_q2, "HandQ2")  \
    X(hand_pose_orientation, hand_q3, "HandQ3")  \
    X(hand_pose_orientation, counter, "Counter") \
    X(hand_pose_orientation, crc, "Crc")
#define POSTURE_SHOULDER_QUAT_SIGNALS(X)                \
    X(posture_shoulder_quat, shoulder_q1, "ShoulderQ1") \
    X(posture_shoulder_quat, shoulder_q2, "ShoulderQ2") \
    X(posture_shoulder_quat, shoulder_q3, "ShoulderQ3") \
    X(posture_shoulder_quat, counter, "Counter")        \
    X(posture_shoulder_quat, crc, "Crc")
#define POSTURE_WRIST_QUAT_SIGNALS(X)          \
    X(posture_wrist_quat, wrist_q1, "WristQ1") \
    X(posture_wrist_quat, wrist_q2, "WristQ2") \
    X(posture_wrist_quat, wrist_q3, "WristQ3") \
    X(posture_wrist_quat, counter, "Counter")  \
    X(posture_wrist_quat, crc, "Crc")
#define POSTURE_ANGLES123_SIGNALS(X)         \
    X(posture_angles123, theta1, "Theta1")   \
    X(posture_angles123, theta2, "Theta2")   \
    X(posture_angles123, theta3, "Theta3")   \
    X(posture_angles123, counter, "Counter") \
    X(posture_angles123, crc, "Crc")
#define POSTURE_ANGLES456_SIGNALS(X)         \
    X(posture_angles456, theta4, "Theta4")   \
    X(posture_angles456, theta5, "Theta5")   \
    X(posture_angles456, theta6, "Theta6")   \
    X(posture_angles456, counter, "Counter") \
    X(posture_angles456, crc, "Crc")
#define POSTURE_ANGLE7_FLAGS_SIGNALS(X)                        \
    X(posture_angle7_flags, theta7, "Theta7")                  \
    X(posture_angle7_flags, estimator_flags, "EstimatorFlags") \
    X(posture_angle7_flags, app_state, "AppState")             \
    X(posture_angle7_flags, counter, "Counter")                \
    X(posture_angle7_flags, crc, "Crc")
#define STATUS_BIAS_SIGNALS(X)               \
    X(status_bias, gyro_bias_x, "GyroBiasX") \
    X(status_bias, gyro_bias_y, "GyroBiasY") \
    X(status_bias, gyro_bias_z, "GyroBiasZ") \
    X(status_bias, counter, "Counter")       \
    X(status_bias, crc, "Crc")
#define STATUS_COUNTERS_SIGNALS(X)                               \
    X(status_counters, rejected_can_frames, "RejectedCanFrames") \
    X(status_counters, rejected_samples, "RejectedSamples")      \
    X(status_counters, lost_adc_frames, "LostAdcFrames")         \
    X(status_counters, incomplete_poses, "IncompletePoses")      \
    X(status_counters, counter, "Counter")                       \
    X(status_counters, crc, "Crc")
#define STATUS_FAULTS_SIGNALS(X)                           \
    X(status_faults, channel_faults, "ChannelFaults")      \
    X(status_faults, frontend_status, "FrontendStatus")    \
    X(status_faults, stale_pose, "StalePose")              \
    X(status_faults, pose_fault, "PoseFault")              \
    X(status_faults, config_source, "ConfigSource")        \
    X(status_faults, can_error_passive, "CanErrorPassive") \
    X(status_faults, can_bus_off_seen, "CanBusOffSeen")    \
    X(status_faults, counter, "Counter")                   \
    X(status_faults, crc, "Crc")

#define CALIBRATION_STATUS_SIGNALS(X)                            \
    X(calibration_status, calibration_state, "CalibrationState") \
    X(calibration_status, verdict, "Verdict")                    \
    X(calibration_status, reasons, "Reasons")                    \
    X(calibration_status, collected, "Collected")                \
    X(calibration_status, target, "Target")                      \
    X(calibration_status, counter, "Counter")                    \
    X(calibration_status, crc, "Crc")
#define CALIBRATION_RESULT_SIGNALS(X)                     \
    X(calibration_result, page, "Page")                   \
    X(calibration_result, upper_arm, "UpperArm")          \
    X(calibration_result, shoulder_x, "ShoulderX")        \
    X(calibration_result, shoulder_z, "ShoulderZ")        \
    X(calibration_result, mount_q1, "MountQ1")            \
    X(calibration_result, mount_q3, "MountQ3")            \
    X(calibration_result, accel_ay, "AccelAY")            \
    X(calibration_result, accel_bx, "AccelBX")            \
    X(calibration_result, accel_bz, "AccelBZ")            \
    X(calibration_result, gyro_bias_y, "GyroBiasY")       \
    X(calibration_result, time_offset, "TimeOffset")      \
    X(calibration_result, sd_forearm, "SdForearm")        \
    X(calibration_result, sd_shoulder_y, "SdShoulderY")   \
    X(calibration_result, sd_mount_q0, "SdMountQ0")       \
    X(calibration_result, sd_mount_q2, "SdMountQ2")       \
    X(calibration_result, sd_accel_ax, "SdAccelAX")       \
    X(calibration_result, sd_accel_az, "SdAccelAZ")       \
    X(calibration_result, sd_accel_by, "SdAccelBY")       \
    X(calibration_result, sd_gyro_bias_x, "SdGyroBiasX")  \
    X(calibration_result, sd_gyro_bias_z, "SdGyroBiasZ")  \
    X(calibration_result, samples_used, "SamplesUsed")    \
    X(calibration_result, residual, "Residual")           \
    X(calibration_result, forearm, "Forearm")             \
    X(calibration_result, shoulder_y, "ShoulderY")        \
    X(calibration_result, mount_q0, "MountQ0")            \
    X(calibration_result, mount_q2, "MountQ2")            \
    X(calibration_result, accel_ax, "AccelAX")            \
    X(calibration_result, accel_az, "AccelAZ")            \
    X(calibration_result, accel_by, "AccelBY")            \
    X(calibration_result, gyro_bias_x, "GyroBiasX")       \
    X(calibration_result, gyro_bias_z, "GyroBiasZ")       \
    X(calibration_result, sd_upper_arm, "SdUpperArm")     \
    X(calibration_result, sd_shoulder_x, "SdShoulderX")   \
    X(calibration_result, sd_shoulder_z, "SdShoulderZ")   \
    X(calibration_result, sd_mount_q1, "SdMountQ1")       \
    X(calibration_result, sd_mount_q3, "SdMountQ3")       \
    X(calibration_result, sd_accel_ay, "SdAccelAY")       \
    X(calibration_result, sd_accel_bx, "SdAccelBX")       \
    X(calibration_result, sd_accel_bz, "SdAccelBZ")       \
    X(calibration_result, sd_gyro_bias_y, "SdGyroBiasY")  \
    X(calibration_result, sd_time_offset, "SdTimeOffset") \
    X(calibration_result, windows_used, "WindowsUsed")    \
    X(calibration_result, iterations, "Iterations")       \
    X(calibration_result, counter, "Counter")             \
    X(calibration_result, crc, "Crc")
#define MESSAGES(X)                                                                            \
    X(config_request, "ConfigRequest", CONFIG_REQUEST, CONFIG_REQUEST_SIGNALS)                 \
    X(config_response, "ConfigResponse", CONFIG_RESPONSE, CONFIG_RESPONSE_SIGNALS)             \
    X(hand_pose_wrist, "HandPoseWrist", HAND_POSE_WRIST, HAND_POSE_WRIST_SIGNALS)              \
    X(hand_pose_orientation, "HandPoseOrientation", HAND_POSE_ORIENTATION,                     \
      HAND_POSE_ORIENTATION_SIGNALS)                                                           \
    X(posture_shoulder_quat, "PostureShoulderQuat", POSTURE_SHOULDER_QUAT,                     \
      POSTURE_SHOULDER_QUAT_SIGNALS)                                                           \
    X(posture_wrist_quat, "PostureWristQuat", POSTURE_WRIST_QUAT, POSTURE_WRIST_QUAT_SIGNALS)  \
    X(posture_angles123, "PostureAngles123", POSTURE_ANGLES123, POSTURE_ANGLES123_SIGNALS)     \
    X(posture_angles456, "PostureAngles456", POSTURE_ANGLES456, POSTURE_ANGLES456_SIGNALS)     \
    X(posture_angle7_flags, "PostureAngle7Flags", POSTURE_ANGLE7_FLAGS,                        \
      POSTURE_ANGLE7_FLAGS_SIGNALS)                                                            \
    X(status_bias, "StatusBias", STATUS_BIAS, STATUS_BIAS_SIGNALS)                             \
    X(status_counters, "StatusCounters", STATUS_COUNTERS, STATUS_COUNTERS_SIGNALS)             \
    X(status_faults, "StatusFaults", STATUS_FAULTS, STATUS_FAULTS_SIGNALS)                     \
    X(calibration_status, "CalibrationStatus", CALIBRATION_STATUS, CALIBRATION_STATUS_SIGNALS) \
    X(calibration_result, "CalibrationResult", CALIBRATION_RESULT, CALIBRATION_RESULT_SIGNALS)

/* The generated functions differ in their raw types; these adapters give every signal the
 * one signature of signal_codec_t. */
#define SIGNAL_ADAPTERS(msg, field, label)                                                        \
    static void set_##msg##_##field(void *m, float value)                                         \
    {                                                                                             \
        ((struct armpose_can_##msg##_t *)m)->field = armpose_can_##msg##_##field##_encode(value); \
    }                                                                                             \
    static float get_##msg##_##field(const void *m)                                               \
    {                                                                                             \
        return armpose_can_##msg##_##field##_decode(                                              \
            ((const struct armpose_can_##msg##_t *)m)->field);                                    \
    }                                                                                             \
    static bool raw_in_range_##msg##_##field(const void *m)                                       \
    {                                                                                             \
        return armpose_can_##msg##_##field##_is_in_range(                                         \
            ((const struct armpose_can_##msg##_t *)m)->field);                                    \
    }
#define SIGNAL_ENTRY(msg, field, label)                                             \
    {label, set_##msg##_##field, get_##msg##_##field, raw_in_range_##msg##_##field, \
     armpose_can_##msg##_##field##_is_in_phys_range},
#define MESSAGE_ADAPTERS(msg, label, upper, signals)                         \
    signals(SIGNAL_ADAPTERS) static const signal_codec_t msg##_signals[] = { \
        signals(SIGNAL_ENTRY)};                                              \
    static int pack_##msg(uint8_t *dst, const void *m)                       \
    {                                                                        \
        return armpose_can_##msg##_pack(dst, m, CAN_FRAME_DLC);              \
    }                                                                        \
    static int unpack_##msg(void *m, const uint8_t *src)                     \
    {                                                                        \
        return armpose_can_##msg##_unpack(m, src, CAN_FRAME_DLC);            \
    }
#define MESSAGE_ENTRY(msg, label, upper, signals)                   \
    {label,         ARMPOSE_CAN_##upper##_FRAME_ID,                 \
     msg##_signals, sizeof msg##_signals / sizeof msg##_signals[0], \
     pack_##msg,    unpack_##msg},
#define MESSAGE_MEMBER(msg, label, upper, signals) struct armpose_can_##msg##_t msg;

MESSAGES(MESSAGE_ADAPTERS)

static const message_codec_t messages[] = {MESSAGES(MESSAGE_ENTRY)};
#define MESSAGE_COUNT (sizeof messages / sizeof messages[0])

typedef union {
    MESSAGES(MESSAGE_MEMBER)
} any_message_t;

static const message_codec_t *message_by_name(const char *name)
{
    for (size_t i = 0; i < MESSAGE_COUNT; i++) {
        if (strcmp(messages[i].name, name) == 0) {
            return &messages[i];
        }
    }
    return NULL;
}

static const message_codec_t *message_by_id(uint32_t id)
{
    for (size_t i = 0; i < MESSAGE_COUNT; i++) {
        if (messages[i].id == id) {
            return &messages[i];
        }
    }
    return NULL;
}

static const signal_codec_t *signal_by_name(const message_codec_t *message, const char *name)
{
    for (size_t i = 0; i < message->signal_count; i++) {
        if (strcmp(message->signals[i].name, name) == 0) {
            return &message->signals[i];
        }
    }
    return NULL;
}

static void print_frame(const hal_can_frame_t *frame)
{
    printf(" %03X ", (unsigned)frame->id);
    for (unsigned i = 0; i < frame->dlc; i++) {
        printf("%02X", (unsigned)frame->data[i]);
    }
}

/* "ID DATA" from the remaining tokens into *frame. */
static bool parse_frame(hal_can_frame_t *frame)
{
    const char *id_text = strtok(NULL, " \t");
    const char *data_text = strtok(NULL, " \t");
    if (id_text == NULL) {
        return false;
    }
    if (data_text == NULL) {
        data_text = "";
    }
    char *end;
    unsigned long id = strtoul(id_text, &end, 16);
    size_t length = strlen(data_text);
    if (*end != '\0' || id > 0xffffffffu || length % 2u != 0 || length > 2u * HAL_CAN_MAX_DLC) {
        return false;
    }
    memset(frame, 0, sizeof *frame);
    frame->id = (uint32_t)id;
    frame->dlc = (uint8_t)(length / 2u);
    for (size_t i = 0; i < frame->dlc; i++) {
        int high = number_text_hex_digit(data_text[2 * i]),
            low = number_text_hex_digit(data_text[2 * i + 1]);
        if (high < 0 || low < 0) {
            return false;
        }
        frame->data[i] = (uint8_t)(high * 16 + low);
    }
    return true;
}

static bool parse_float(const char *text, float *value)
{
    char *end;
    double d = strtod(text, &end);
    if (end == text || *end != '\0') {
        return false;
    }
    *value = (float)d;
    return true;
}

static bool parse_floats(const char *text, float *values, size_t count)
{
    char buffer[LINE_MAX_CHARS];
    if (strlen(text) >= sizeof buffer) {
        return false;
    }
    strcpy(buffer, text);
    char *cursor = buffer;
    for (size_t i = 0; i < count; i++) {
        char *comma = strchr(cursor, ',');
        if ((comma == NULL) != (i + 1 == count)) {
            return false;
        }
        if (comma != NULL) {
            *comma = '\0';
        }
        if (!parse_float(cursor, &values[i])) {
            return false;
        }
        if (comma != NULL) {
            cursor = comma + 1;
        }
    }
    return true;
}

static bool parse_u32(const char *text, uint32_t *value)
{
    char *end;
    unsigned long u = strtoul(text, &end, 0);
    if (end == text || *end != '\0' || text[0] == '-' || u > 0xffffffffu) {
        return false;
    }
    *value = (uint32_t)u;
    return true;
}

/* Next "key=value" token: false at the end of the line. */
static bool next_pair(char **key, char **value)
{
    char *token = strtok(NULL, " \t");
    if (token == NULL) {
        return false;
    }
    char *equals = strchr(token, '=');
    *key = token;
    *value = equals != NULL ? equals + 1 : token + strlen(token);
    if (equals != NULL) {
        *equals = '\0';
    }
    return true;
}

static void command_encode(void)
{
    const char *name = strtok(NULL, " \t");
    const message_codec_t *message = name != NULL ? message_by_name(name) : NULL;
    if (message == NULL) {
        printf("error unknown message\n");
        return;
    }
    any_message_t m;
    memset(&m, 0, sizeof m);
    char *key, *text;
    while (next_pair(&key, &text)) {
        const signal_codec_t *signal = signal_by_name(message, key);
        float value;
        if (signal == NULL || !parse_float(text, &value)) {
            printf("error bad signal %s\n", key);
            return;
        }
        if (strcmp(key, "Crc") == 0) {
            continue;
        }
        /* The generated encoders convert float to integer: undefined past the integer's
         * range, so nothing outside the DBC range gets that far. */
        if (!signal->phys_in_range(value)) {
            printf("error out_of_range %s\n", key);
            return;
        }
        signal->set(&m, value);
    }
    hal_can_frame_t frame;
    memset(&frame, 0, sizeof frame);
    frame.id = message->id;
    frame.dlc = CAN_FRAME_DLC;
    if (message->pack(frame.data, &m) != (int)CAN_FRAME_DLC) {
        printf("error pack\n");
        return;
    }
    can_frame_seal(&frame);
    printf("frame");
    print_frame(&frame);
    printf("\n");
}

static void command_decode(void)
{
    hal_can_frame_t frame;
    if (!parse_frame(&frame)) {
        printf("error bad frame\n");
        return;
    }
    const message_codec_t *message = message_by_id(frame.id);
    can_reject_t reject = CAN_REJECT_NONE;
    if (message == NULL) {
        reject = CAN_REJECT_UNKNOWN_ID;
    } else if (frame.dlc != CAN_FRAME_DLC) {
        reject = CAN_REJECT_BAD_DLC;
    } else if (!can_frame_crc_ok(&frame)) {
        reject = CAN_REJECT_BAD_CRC;
    }
    if (reject != CAN_REJECT_NONE) {
        printf("reject %s\n", can_reject_name(reject));
        return;
    }
    any_message_t m;
    if (message->unpack(&m, frame.data) != 0) {
        printf("error unpack\n");
        return;
    }
    printf("message %s", message->name);
    for (size_t i = 0; i < message->signal_count; i++) {
        const signal_codec_t *signal = &message->signals[i];
        printf(" %s=%.9g%s", signal->name, (double)signal->get(&m),
               signal->raw_in_range(&m) ? "" : "!");
    }
    printf("\n");
}

typedef struct {
    hand_pose_link_t hand_pose;
    config_link_t config;
} links_t;

static void links_init(links_t *links)
{
    hand_pose_link_init(&links->hand_pose);
    config_link_init(&links->config);
}

static void command_link(links_t *links)
{
    hal_can_frame_t frame;
    if (!parse_frame(&frame)) {
        printf("error bad frame\n");
        return;
    }
    if (hand_pose_link_handles(frame.id)) {
        hand_pose_t pose;
        hand_pose_link_result_t result = hand_pose_link_receive(&links->hand_pose, &frame, &pose);
        if (result.reject != CAN_REJECT_NONE) {
            printf("reject %s", can_reject_name(result.reject));
        } else if (result.pose_ready) {
            printf("pose counter=%u wrist=%.9g,%.9g,%.9g hand=%.9g,%.9g,%.9g,%.9g",
                   (unsigned)pose.counter, (double)pose.wrist_m.x, (double)pose.wrist_m.y,
                   (double)pose.wrist_m.z, (double)pose.hand.w, (double)pose.hand.x,
                   (double)pose.hand.y, (double)pose.hand.z);
        } else {
            printf("pending");
        }
        printf("%s\n", result.orphan_dropped ? " orphan" : "");
        return;
    }
    if (frame.id == CONFIG_LINK_REQUEST_ID) {
        can_config_request_t request;
        can_reject_t reject = config_link_receive(&links->config, &frame, &request);
        if (reject != CAN_REJECT_NONE) {
            printf("reject %s\n", can_reject_name(reject));
        } else {
            printf("config op=%u param=%u value=%.9g counter=%u result=%u\n",
                   (unsigned)request.operation, (unsigned)request.parameter_id,
                   (double)request.value, (unsigned)request.counter, (unsigned)request.result);
        }
        return;
    }
    printf("reject %s\n", can_reject_name(CAN_REJECT_UNKNOWN_ID));
}

static void print_frames(uint32_t changed, const hal_can_frame_t *frames, size_t count)
{
    printf("frames %u", (unsigned)changed);
    for (size_t i = 0; i < count; i++) {
        print_frame(&frames[i]);
    }
    printf("\n");
}

static bool parse_quat(const char *text, quat_t *q)
{
    float v[4];
    if (!parse_floats(text, v, 4)) {
        return false;
    }
    *q = (quat_t){v[0], v[1], v[2], v[3]};
    return true;
}

static bool parse_counter(const char *text, uint8_t *counter)
{
    uint32_t value;
    if (!parse_u32(text, &value) || value > 255u) {
        return false;
    }
    *counter = (uint8_t)value;
    return true;
}

static void command_posture(void)
{
    can_posture_t posture = {QUAT_IDENTITY, QUAT_IDENTITY, {0}, 0, 0};
    uint8_t counter = 0;
    char *key, *text;
    while (next_pair(&key, &text)) {
        uint32_t u = 0;
        bool ok;
        if (strcmp(key, "counter") == 0) {
            ok = parse_counter(text, &counter);
        } else if (strcmp(key, "qs") == 0) {
            ok = parse_quat(text, &posture.shoulder);
        } else if (strcmp(key, "qw") == 0) {
            ok = parse_quat(text, &posture.wrist);
        } else if (strcmp(key, "theta") == 0) {
            ok = parse_floats(text, posture.theta_rad, 7);
        } else if (strcmp(key, "flags") == 0) {
            ok = parse_u32(text, &posture.estimator_flags);
        } else if (strcmp(key, "state") == 0) {
            ok = parse_u32(text, &u) && u <= 255u;
            posture.app_state = (uint8_t)u;
        } else {
            ok = false;
        }
        if (!ok) {
            printf("error bad argument %s\n", key);
            return;
        }
    }
    hal_can_frame_t frames[CAN_PUBLISH_POSTURE_FRAMES];
    uint32_t changed = can_publish_posture(&posture, counter, frames);
    print_frames(changed, frames, CAN_PUBLISH_POSTURE_FRAMES);
}

static void command_status(void)
{
    can_status_t status;
    memset(&status, 0, sizeof status);
    uint8_t counter = 0;
    char *key, *text;
    while (next_pair(&key, &text)) {
        float bias[3];
        uint32_t u = 0;
        bool ok = true;
        if (strcmp(key, "counter") == 0) {
            ok = parse_counter(text, &counter);
        } else if (strcmp(key, "bias") == 0) {
            ok = parse_floats(text, bias, 3);
            status.gyro_bias_radps = (vec3_t){bias[0], bias[1], bias[2]};
        } else if (strcmp(key, "rejected_can") == 0) {
            ok = parse_u32(text, &status.rejected_can_frames);
        } else if (strcmp(key, "rejected_samples") == 0) {
            ok = parse_u32(text, &status.rejected_samples);
        } else if (strcmp(key, "lost_adc") == 0) {
            ok = parse_u32(text, &status.lost_adc_frames);
        } else if (strcmp(key, "incomplete") == 0) {
            ok = parse_u32(text, &status.incomplete_poses);
        } else if (strcmp(key, "frontend") == 0) {
            ok = parse_u32(text, &status.frontend_status);
        } else if (parse_u32(text, &u) && u <= 1u) {
            bool flag = u != 0u;
            if (strcmp(key, "stale") == 0) {
                status.pose_stale = flag;
            } else if (strcmp(key, "pose_fault") == 0) {
                status.pose_fault = flag;
            } else if (strcmp(key, "flash") == 0) {
                status.config_from_flash = flag;
            } else if (strcmp(key, "error_passive") == 0) {
                status.can_error_passive = flag;
            } else if (strcmp(key, "bus_off") == 0) {
                status.can_bus_off_seen = flag;
            } else {
                ok = false;
            }
        } else {
            ok = false;
        }
        if (!ok) {
            printf("error bad argument %s\n", key);
            return;
        }
    }
    hal_can_frame_t frames[CAN_PUBLISH_STATUS_FRAMES];
    uint32_t changed = can_publish_status(&status, counter, frames);
    print_frames(changed, frames, CAN_PUBLISH_STATUS_FRAMES);
}

static void command_response(void)
{
    can_config_response_t response = {0, 0, 0, 0.0f, 0};
    char *key, *text;
    while (next_pair(&key, &text)) {
        uint32_t u = 0;
        bool ok;
        if (strcmp(key, "value") == 0) {
            ok = parse_float(text, &response.value);
        } else if (parse_u32(text, &u) && u <= 255u) {
            ok = true;
            if (strcmp(key, "op") == 0) {
                response.operation = (uint8_t)u;
            } else if (strcmp(key, "param") == 0) {
                response.parameter_id = (uint8_t)u;
            } else if (strcmp(key, "result") == 0) {
                response.result = (uint8_t)u;
            } else if (strcmp(key, "counter") == 0) {
                response.counter = (uint8_t)u;
            } else {
                ok = false;
            }
        } else {
            ok = false;
        }
        if (!ok) {
            printf("error bad argument %s\n", key);
            return;
        }
    }
    hal_can_frame_t frame;
    config_link_encode_response(&response, &frame);
    print_frames(0, &frame, 1);
}

static void command_calibration_status(void)
{
    can_calibration_status_t status;
    memset(&status, 0, sizeof status);
    uint8_t counter = 0;
    char *key, *text;
    while (next_pair(&key, &text)) {
        uint32_t u = 0;
        bool ok = true;
        if (strcmp(key, "counter") == 0) {
            ok = parse_counter(text, &counter);
        } else if (strcmp(key, "collected") == 0) {
            ok = parse_float(text, &status.collected_s);
        } else if (strcmp(key, "reasons") == 0) {
            ok = parse_u32(text, &status.reasons);
        } else if (strcmp(key, "target") == 0) {
            ok = parse_u32(text, &status.target_s);
        } else if (parse_u32(text, &u) && u <= 255u) {
            if (strcmp(key, "state") == 0) {
                status.state = (uint8_t)u;
            } else if (strcmp(key, "verdict") == 0) {
                status.verdict = (uint8_t)u;
            } else {
                ok = false;
            }
        } else {
            ok = false;
        }
        if (!ok) {
            printf("error bad argument %s\n", key);
            return;
        }
    }
    hal_can_frame_t frame;
    uint32_t changed = calibration_link_encode_status(&status, counter, &frame);
    print_frames(changed, &frame, 1);
}

/* calibration-page page=P counter=C values=V0,...,V18 sd=S0,...,S18 samples=N windows=N
 * iterations=N residual=R */
static void command_calibration_page(void)
{
    can_calibration_values_t values;
    memset(&values, 0, sizeof values);
    uint8_t counter = 0;
    uint32_t page = 0;
    char *key, *text;
    while (next_pair(&key, &text)) {
        bool ok;
        if (strcmp(key, "counter") == 0) {
            ok = parse_counter(text, &counter);
        } else if (strcmp(key, "page") == 0) {
            ok = parse_u32(text, &page);
        } else if (strcmp(key, "values") == 0) {
            ok = parse_floats(text, values.value, CALIBRATION_LINK_VALUES);
        } else if (strcmp(key, "sd") == 0) {
            ok = parse_floats(text, values.deviation, CALIBRATION_LINK_VALUES);
        } else if (strcmp(key, "samples") == 0) {
            ok = parse_u32(text, &values.samples_used);
        } else if (strcmp(key, "windows") == 0) {
            ok = parse_u32(text, &values.windows_used);
        } else if (strcmp(key, "iterations") == 0) {
            ok = parse_u32(text, &values.iterations);
        } else if (strcmp(key, "residual") == 0) {
            ok = parse_float(text, &values.residual_rad);
        } else {
            ok = false;
        }
        if (!ok) {
            printf("error bad argument %s\n", key);
            return;
        }
    }
    hal_can_frame_t frame;
    uint32_t changed = calibration_link_encode_page(&values, page, counter, &frame);
    print_frames(changed, &frame, 1);
}

int main(void)
{
    links_t links;
    links_init(&links);
    char line[LINE_MAX_CHARS];
    while (fgets(line, sizeof line, stdin) != NULL) {
        line[strcspn(line, "\r\n")] = '\0';
        const char *command = strtok(line, " \t");
        if (command == NULL) {
            printf("error empty line\n");
        } else if (strcmp(command, "encode") == 0) {
            command_encode();
        } else if (strcmp(command, "decode") == 0) {
            command_decode();
        } else if (strcmp(command, "link") == 0) {
            command_link(&links);
        } else if (strcmp(command, "link-reset") == 0) {
            links_init(&links);
            printf("ok\n");
        } else if (strcmp(command, "posture") == 0) {
            command_posture();
        } else if (strcmp(command, "status") == 0) {
            command_status();
        } else if (strcmp(command, "response") == 0) {
            command_response();
        } else if (strcmp(command, "calibration-status") == 0) {
            command_calibration_status();
        } else if (strcmp(command, "calibration-page") == 0) {
            command_calibration_page();
        } else {
            printf("error unknown command %s\n", command);
        }
        fflush(stdout);
    }
    return 0;
}
