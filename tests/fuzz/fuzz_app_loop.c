/* Fuzz target: the board's configuration handling end to end, app_loop over the fake HAL.
 *
 * Input: three header bytes, then up to EVENTS_MAX events, each a kind byte and its
 * payload (reads past the end give zeros).
 *   header[0] bits 0..1  start: 0, 1 fresh boot on empty storage; 2 boot from a saved
 *                        record; 3 a board already tracking (a snapshot taken once)
 *             bit 2      the clock fails at boot; bit 3 the last reset was the watchdog's
 *   header[1]            the n-th storage erase (low nibble) / write (high nibble) fails
 *   header[2]            bytes a failing write gets through before it stops
 *   kind, low nibble:
 *     0..5   ConfigRequest  [op][param][value mode][value: 4][counter][corruption]
 *     6..7   hand pose      [flags][corruption]
 *     8..11  ADC frame(s)   [flags][repeat][sequence step][channel][count: 4]
 *     12     any frame      [id][dlc][data: 8]
 *     13     time passes    [ms: 2]
 *     14     the bus        [mailboxes freed per poll, status bits]
 *     15     reboot
 *   The high nibble modifies (per kind: raw operation or parameter byte, raw counter,
 *   corrupted frame...). Most events are thus well-formed, with a valid CRC and the next
 *   counter, so that they reach the configuration code rather than the guard.
 *
 * Checked after every event: every transmitted frame is 8 bytes with a valid CRC and one of
 * the board's identifiers; each request that the receive model says was accepted is served
 * and answered, echoing counter, operation and parameter, with a result and value that
 * agree with the settings before and after; answers leave in order, and one that never
 * leaves is counted in tx_dropped; no flash save while a patient is tracked, nor sooner
 * than APP_LOOP_SAVE_INTERVAL_US after the last (where the loop rations saves); the settings
 * always validate; after a reboot they are what was last saved (or defaults); the posture
 * output is finite and the state in range. */
#include <math.h>
#include <stdbool.h>
#include <string.h>

#include "adc_encode.h"
#include "app_loop.h"
#include "app_settings.h"
#include "can_crc8.h"
#include "can_frame_guard.h"
#include "config_link.h"
#include "fake_hal_board.h"
#include "fake_hal_storage.h"
#include "fuzz_target.h"
#include "hand_pose_link.h"
#include "settings_store.h"

#define EVENTS_MAX 256u
/* ADC frames per input at most: the estimator step is what costs, keep inputs fast. */
#define STEPS_MAX 768u
#define WARMUP_MS 1100u                   /* a second of initialisation, then tracking */
#define OWED_MAX (APP_LOOP_TX_QUEUE + 1u) /* the queue's worth, and the answer just queued */
#define SAVE_ATTEMPTS_MAX 8u
#define DEG 0.01745329251994329577f

static const float resting_theta[7] = {20.0f * DEG, 45.0f * DEG, 10.0f * DEG, 5.0f * DEG,
                                       10.0f * DEG, 40.0f * DEG, -10.0f * DEG};

/* Values that sit on or next to a bound of some parameter, and the floats that are not
 * numbers one would think of. */
static const uint32_t value_table[] = {
    0x00000000u,
    /* 0 */ 0x80000000u,
    /* -0 */ 0x3e99999au, /* 0.30 */
    0x3e8a3d71u,
    /* 0.27 */ 0x3dcccccdu,
    /* 0.10 */ 0x3e6147aeu, /* 0.22 */
    0x3d4ccccdu,
    /* 0.05 */ 0x3f000000u,
    /* 0.5 */ 0x3f800000u, /* 1 */
    0x40000000u,
    /* 2 */ 0x40a00000u,
    /* 5 */ 0x41200000u, /* 10 */
    0x41a00000u,
    /* 20 */ 0x41c80000u,
    /* 25 */ 0x42480000u, /* 50 */
    0x42c80000u,
    /* 100 */ 0x42fa0000u,
    /* 125 */ 0x43480000u, /* 200 */
    0x437a0000u,
    /* 250 */ 0x43fa0000u,
    /* 500 */ 0x447a0000u, /* 1000 */
    0x447a4000u,
    /* 1001 */ 0x466a6000u,
    /* 15000 */ 0x476a6000u, /* 60000 */
    0x476a6100u,
    /* 60001 */ 0x4b800000u,
    /* 2^24 */ 0x4b800001u, /* 2^24+2 */
    0x3f7fffffu,
    /* 1 - ulp */ 0x42c80001u,
    /* 100 + ulp */ 0x42c70000u, /* 99.5 */
    0x00000001u,
    /* least denormal */ 0x007fffffu, /* largest denormal */
    0x00800000u,
    /* FLT_MIN */ 0x7f7fffffu,
    /* FLT_MAX */ 0x7f800000u, /* +inf */
    0xff800000u,
    /* -inf */ 0x7fc00000u,
    /* quiet NaN */ 0x7f800001u, /* signalling */
    0xffc00000u,
    /* -NaN */ 0xbf800000u,
    /* -1 */ 0x3a83126fu, /* 0.001 */
};
#define VALUE_TABLE_SIZE (sizeof value_table / sizeof value_table[0])

typedef struct {
    bool synced;
    uint8_t last;
} request_channel_t;

/* An accepted request, with what is needed to judge its answer. */
typedef struct {
    uint8_t operation; /* low nibble, as the response carries it */
    uint8_t parameter;
    uint8_t counter;
    uint32_t value_bits;
    app_state_t state; /* before the request */
    uint32_t faults;
    app_settings_t before;
    app_settings_t after;
    bool saved; /* config_saves went up */
    bool storage_error;
} served_t;

/* A response queued and not yet seen on the bus. It leaves in queue order, or is lost with
 * tx_dropped counting it: dropped_mark is tx_dropped when it was queued. */
typedef struct {
    hal_can_frame_t frame;
    uint32_t dropped_mark;
} owed_t;

/* Everything a run carries besides the loop and the fakes, so that a snapshot holds it. */
typedef struct {
    app_loop_t loop;
    uint64_t time_us;
    uint32_t sequence;
    uint8_t pose_counter;
    uint8_t request_counter;
    request_channel_t channel;
    uint32_t room; /* mailboxes freed before each poll */
    bool clock_fails;
    /* The stored settings: the last reported save, and attempts since then that reported
     * a failure but may have written a whole record all the same. */
    bool saved_valid;
    app_settings_t saved;
    uint32_t attempts;
    app_settings_t attempt[SAVE_ATTEMPTS_MAX];
    bool attempts_overflowed;
    /* Save attempts (OK or storage error) since boot, for the flash wear limit. */
    bool attempted_since_boot;
    uint64_t last_attempt_us;
    /* Responses in queue order. */
    owed_t owed[OWED_MAX];
    uint32_t owed_head, owed_count;
    uint32_t steps;
} driver_t;

static driver_t d;
static test_resting_arm_t arm;
static hal_can_frame_t pose_frames[2]; /* the resting arm's pose, counter and CRC unset */
static app_settings_t defaults;

static bool snapshot_ready;
static driver_t snapshot_driver;
static fake_board_t snapshot_board;
static fake_storage_t snapshot_storage;

/* ---------------------------------------------------------------------------------------
 * Inputs to the board */

static void put_int16(uint8_t *data, float value, float scale)
{
    int16_t raw = (int16_t)lroundf(value / scale);
    data[0] = (uint8_t)((uint16_t)raw & 0xffu);
    data[1] = (uint8_t)((uint16_t)raw >> 8);
}

static void setup_once(void)
{
    static bool done;
    if (done) {
        return;
    }
    done = true;
    arm = test_resting_arm(resting_theta);
    app_settings_default(&defaults);
    pose_frames[0] = (hal_can_frame_t){.id = HAND_POSE_LINK_WRIST_ID, .dlc = 8u};
    pose_frames[1] = (hal_can_frame_t){.id = HAND_POSE_LINK_ORIENTATION_ID, .dlc = 8u};
    put_int16(&pose_frames[0].data[0], arm.pose.wrist_m.x, 5e-5f);
    put_int16(&pose_frames[0].data[2], arm.pose.wrist_m.y, 5e-5f);
    put_int16(&pose_frames[0].data[4], arm.pose.wrist_m.z, 5e-5f);
    quat_t q = arm.pose.qh;
    if (q.w < 0.0f) { /* the protocol sends the hemisphere with q0 >= 0 */
        q = (quat_t){-q.w, -q.x, -q.y, -q.z};
    }
    put_int16(&pose_frames[1].data[0], q.x, 1.0f / 32767.0f);
    put_int16(&pose_frames[1].data[2], q.y, 1.0f / 32767.0f);
    put_int16(&pose_frames[1].data[4], q.z, 1.0f / 32767.0f);
}

/* The receive model of a ConfigRequest frame (can_frame_guard.h, config_link.h): 8 bytes, a
 * valid CRC and any counter but a repeat of the last accepted one. */
static bool request_acceptable(const hal_can_frame_t *frame)
{
    if (frame->id != CONFIG_LINK_REQUEST_ID || frame->dlc != 8u ||
        can_crc8_frame(frame->id, frame->data) != frame->data[7]) {
        return false;
    }
    uint8_t counter = frame->data[6] & 0x0fu;
    return !(d.channel.synced && d.channel.last == counter);
}

static float settings_value(const app_settings_t *settings, uint32_t parameter)
{
    float value = NAN;
    FUZZ_CHECK(app_settings_get(settings, parameter, &value) == APP_SETTINGS_OK);
    return value;
}

static uint32_t bits_of(float value)
{
    uint32_t bits;
    memcpy(&bits, &value, sizeof bits);
    return bits;
}

static void poll(void)
{
    fake_board.now_us = d.time_us;
    fake_board.tx_room = d.room;
    (void)app_loop_poll(&d.loop);
}

static void check_response(const served_t *e, const hal_can_frame_t *frame);

static void owe(const hal_can_frame_t *frame, uint32_t dropped_mark)
{
    /* At most a queue's worth can still be waiting: anything older was lost, and counted. */
    if (d.owed_count == OWED_MAX) {
        FUZZ_CHECK(d.loop.counters.tx_dropped > d.owed[d.owed_head].dropped_mark);
        d.owed_head = (d.owed_head + 1u) % OWED_MAX;
        d.owed_count--;
    }
    d.owed[(d.owed_head + d.owed_count) % OWED_MAX] = (owed_t){*frame, dropped_mark};
    d.owed_count++;
}

/* The answer to the request of this poll: queued last (nothing is queued after it without
 * an ADC frame), so the newest frame in the queue, or if the queue has emptied the last one
 * sent in this poll; no other answer with its operation, parameter and counter is owed
 * (deliver). NULL when it never made it into the queue. */
static const hal_can_frame_t *answer_of(const served_t *e, uint32_t sent_before)
{
    const hal_can_frame_t *f = NULL;
    if (d.loop.tx_count > 0u) {
        f = &d.loop.tx_queue[(d.loop.tx_head + d.loop.tx_count - 1u) % APP_LOOP_TX_QUEUE];
    } else if (fake_board.tx_count > sent_before) {
        f = &fake_board.tx[fake_board.tx_count - 1u];
    }
    if (f == NULL || f->id != CONFIG_LINK_RESPONSE_ID || (f->data[0] & 0x0fu) != e->operation ||
        f->data[1] != e->parameter || (f->data[6] & 0x0fu) != e->counter) {
        return NULL;
    }
    return f;
}

/* A frame received and one poll. A request that the receive model accepts must be served
 * and answered; the answer is judged at once and then owed until it is seen on the bus. */
static void deliver(const hal_can_frame_t *frame)
{
    served_t e;
    memset(&e, 0, sizeof e);
    e.operation = frame->data[0] & 0x0fu;
    e.parameter = frame->data[1];
    e.counter = frame->data[6] & 0x0fu;
    e.value_bits = (uint32_t)frame->data[2] | (uint32_t)frame->data[3] << 8 |
                   (uint32_t)frame->data[4] << 16 | (uint32_t)frame->data[5] << 24;
    e.state = d.loop.app.state;
    e.faults = d.loop.app.faults;
    e.before = d.loop.app.settings;
    app_loop_counters_t counters = d.loop.counters;
    uint32_t sent_before = fake_board.tx_count;

    bool accepted = request_acceptable(frame);
    if (accepted) {
        /* An answer is known by the operation, parameter and counter it echoes: while one
         * with the same three is queued, a new one could not be told from it. */
        for (uint32_t i = 0; i < d.owed_count; i++) {
            const hal_can_frame_t *o = &d.owed[(d.owed_head + i) % OWED_MAX].frame;
            if ((o->data[0] & 0x0fu) == e.operation && o->data[1] == e.parameter &&
                (o->data[6] & 0x0fu) == e.counter) {
                return;
            }
        }
        d.channel.synced = true;
        d.channel.last = e.counter;
    }
    fake_board_receive(frame);
    poll();
    FUZZ_CHECK(fake_board.rx_count == 0u);

    FUZZ_CHECK(d.loop.counters.config_requests == counters.config_requests + (accepted ? 1u : 0u));
    e.after = d.loop.app.settings;
    e.saved = d.loop.counters.config_saves != counters.config_saves;
    e.storage_error = d.loop.counters.storage_errors != counters.storage_errors;
    if (!accepted) {
        FUZZ_CHECK(memcmp(&e.before, &e.after, sizeof e.before) == 0);
        FUZZ_CHECK(!e.saved && !e.storage_error);
        return;
    }
    if (e.saved || e.storage_error) {
#ifdef APP_LOOP_SAVE_INTERVAL_US
        /* Erases are rationed, failed ones included: a flood must not wear the flash. */
        FUZZ_CHECK(!d.attempted_since_boot ||
                   d.time_us - d.last_attempt_us >= APP_LOOP_SAVE_INTERVAL_US);
#endif
        d.attempted_since_boot = true;
        d.last_attempt_us = d.time_us;
    }
    if (e.saved) {
        d.saved_valid = true;
        d.saved = e.after;
        d.attempts = 0;
        d.attempts_overflowed = false;
    } else if (e.storage_error) {
        if (d.attempts < SAVE_ATTEMPTS_MAX) {
            d.attempt[d.attempts++] = e.after;
        } else {
            d.attempts_overflowed = true;
        }
    }
    const hal_can_frame_t *answer = answer_of(&e, sent_before);
    if (answer == NULL) {
        /* Not queued: the board must have counted it as not sent. */
        FUZZ_CHECK(d.loop.counters.tx_dropped > counters.tx_dropped);
        return;
    }
    check_response(&e, answer);
    owe(answer, counters.tx_dropped);
}

static void send_poses(uint8_t flags, uint8_t corruption)
{
    if (!(flags & 0x10u)) {
        d.pose_counter = can_counter_next(d.pose_counter);
    }
    hal_can_frame_t frames[2] = {pose_frames[0], pose_frames[1]};
    for (unsigned i = 0; i < 2u; i++) {
        frames[i].data[6] = d.pose_counter;
        can_frame_seal(&frames[i]);
    }
    if (flags & 0x08u) { /* a bit error on the way, or a resealed nonsense value */
        hal_can_frame_t *f = &frames[(corruption >> 7) & 1u];
        f->data[(corruption >> 3) & 7u] ^= (uint8_t)(1u << (corruption & 7u));
        if (flags & 0x20u) {
            can_frame_seal(f);
        }
    }
    unsigned first = (flags & 0x04u) ? 1u : 0u;
    for (unsigned k = 0; k < 2u; k++) {
        unsigned i = first ^ k;
        if (!(flags & (1u << i))) {
            fake_board_receive(&frames[i]);
        }
    }
}

static void config_request(fuzz_input_t *in, uint8_t modifiers)
{
    uint8_t op = fuzz_u8(in);
    uint8_t parameter = fuzz_u8(in);
    uint8_t mode = fuzz_u8(in);
    uint32_t raw = fuzz_u32(in);
    uint8_t counter = fuzz_u8(in);
    uint8_t corruption = fuzz_u8(in);

    uint32_t bits = raw;
    switch (mode & 3u) {
        case 0: /* as given: any pattern */
            break;
        case 1:
            bits = value_table[(mode >> 2) % VALUE_TABLE_SIZE];
            break;
        case 2: /* up to 128 ulps either side of a table value (unsigned: wraps, never UB) */
            bits = value_table[(mode >> 2) % VALUE_TABLE_SIZE] + (raw & 0xffu) - 128u;
            break;
        default: { /* a whole number, as the rates and timeouts take */
            float whole = (float)(raw % 70001u);
            memcpy(&bits, &whole, sizeof bits);
            break;
        }
    }
    hal_can_frame_t frame = {.id = CONFIG_LINK_REQUEST_ID, .dlc = 8u};
    frame.data[0] = (modifiers & 0x1u) ? op : (uint8_t)(op % 6u);
    frame.data[1] = (modifiers & 0x2u) ? parameter : (uint8_t)(parameter % 10u);
    memcpy(&frame.data[2], &bits, 4); /* little-endian IEEE float, as the DBC says */
    if (modifiers & 0x4u) {
        frame.data[6] = counter;
    } else {
        d.request_counter = can_counter_next(d.request_counter);
        frame.data[6] = d.request_counter;
    }
    can_frame_seal(&frame);
    if (modifiers & 0x8u) {
        frame.data[(corruption >> 3) & 7u] ^= (uint8_t)(1u << (corruption & 7u));
    }
    deliver(&frame);
}

static void adc_frames(fuzz_input_t *in, uint8_t modifiers)
{
    uint8_t flags = fuzz_u8(in);
    uint8_t repeat = fuzz_u8(in);
    uint8_t step = fuzz_u8(in);
    uint8_t channel = fuzz_u8(in);
    uint32_t count = fuzz_u32(in);
    unsigned n = (flags & 0x20u) ? 1u + (repeat % 32u) : 1u;
    for (unsigned k = 0; k < n && d.steps < STEPS_MAX; k++, d.steps++) {
        if (!(flags & 0x10u)) {
            d.time_us += 1000u;
        }
        if (!(flags & 0x01u)) {
            /* modifier bit 0: the robot repeats its counter (a stuck sender) */
            send_poses((modifiers & 0x1u) ? 0x10u : 0x00u, 0u);
        }
        if (flags & 0x04u) {
            d.sequence += 1u + (step % 8u);
        } else if (flags & 0x08u) {
            d.sequence -= step % 3u; /* a repeat or a frame from the past */
        } else {
            d.sequence++;
        }
        fake_board.frame = (hal_adc_frame_t){.sequence = d.sequence, .time_us = d.time_us};
        test_adc_encode(&arm.reading, APP_LOOP_OVERSAMPLE, d.sequence & 1u, fake_board.frame.sums);
        if (flags & 0x02u) { /* a channel reads anything at all */
            fake_board.frame.sums[channel % HAL_ADC_CHANNELS] = count;
            if (modifiers & 0x4u) {
                fake_board.frame.sums[(channel >> 4) % HAL_ADC_CHANNELS] = ~count;
            }
        }
        fake_board.frame_pending = true;
        app_settings_t before = d.loop.app.settings;
        poll();
        FUZZ_CHECK(!fake_board.frame_pending || !fake_board.sampling_started);
        /* Samples and poses never touch the settings. */
        FUZZ_CHECK(memcmp(&before, &d.loop.app.settings, sizeof before) == 0);
        poll(); /* the loop feeds mailboxes between frames as well */
        FUZZ_CHECK(fake_board.rx_count == 0u);
    }
}

static void any_frame(fuzz_input_t *in, uint8_t modifiers)
{
    static const uint32_t ids[4] = {HAND_POSE_LINK_WRIST_ID, HAND_POSE_LINK_ORIENTATION_ID,
                                    CONFIG_LINK_REQUEST_ID, CONFIG_LINK_RESPONSE_ID};
    uint8_t id = fuzz_u8(in);
    hal_can_frame_t frame = {.id = (modifiers & 0x1u) ? ((uint32_t)id << 3 & 0x7ffu) : ids[id % 4u],
                             .dlc = fuzz_u8(in)};
    for (unsigned b = 0; b < HAL_CAN_MAX_DLC; b++) {
        frame.data[b] = fuzz_u8(in);
    }
    if (!(modifiers & 0x2u)) {
        can_frame_seal(&frame);
    }
    deliver(&frame);
}

static void reboot(void)
{
    FUZZ_CHECK(fake_board.rx_count == 0u);
    /* What was in the transmit queue is lost with the RAM. */
    d.owed_count = 0;
    d.attempted_since_boot = false;
    d.channel.synced = false;
    fake_board.frame_pending = false;
    app_loop_boot_t boot = app_loop_boot(&d.loop);
    FUZZ_CHECK(boot == (d.clock_fails ? APP_LOOP_BOOT_CLOCK : APP_LOOP_BOOT_OK));
    FUZZ_CHECK(d.loop.app.state == APP_STATE_WAITING_POSE);
    const app_settings_t *now = &d.loop.app.settings;
    if (d.loop.settings_source != SETTINGS_SOURCE_FLASH) {
        FUZZ_CHECK(!d.saved_valid); /* a reported save is never lost */
        FUZZ_CHECK(memcmp(now, &defaults, sizeof defaults) == 0);
        return;
    }
    bool known =
        (d.saved_valid && memcmp(now, &d.saved, sizeof d.saved) == 0) || d.attempts_overflowed;
    for (uint32_t i = 0; i < d.attempts && !known; i++) {
        known = memcmp(now, &d.attempt[i], sizeof d.attempt[i]) == 0;
    }
    FUZZ_CHECK(known);
}

/* ---------------------------------------------------------------------------------------
 * Checks */

static bool finite_quat(quat_t q)
{
    return isfinite(q.w) && isfinite(q.x) && isfinite(q.y) && isfinite(q.z);
}

static bool finite_output(const estimator_output_t *out)
{
    bool ok = finite_quat(out->qs) && finite_quat(out->qe) && finite_quat(out->qw) &&
              isfinite(out->gyro_bias_radps.x) && isfinite(out->gyro_bias_radps.y) &&
              isfinite(out->gyro_bias_radps.z);
    for (int i = 0; i < 7; i++) {
        ok = ok && isfinite(out->theta_rad[i]);
    }
    return ok;
}

static bool valid_parameter(uint8_t parameter)
{
    return parameter >= CAN_CONFIG_PARAM_UPPER_ARM_LENGTH && parameter < CAN_CONFIG_PARAM_COUNT;
}

static void check_response(const served_t *e, const hal_can_frame_t *frame)
{
    FUZZ_CHECK(frame->dlc == CAN_FRAME_DLC && can_frame_crc_ok(frame));
    uint8_t operation = frame->data[0] & 0x0fu;
    uint8_t result = frame->data[0] >> 4;
    uint32_t value_bits = (uint32_t)frame->data[2] | (uint32_t)frame->data[3] << 8 |
                          (uint32_t)frame->data[4] << 16 | (uint32_t)frame->data[5] << 24;
    float value, requested;
    memcpy(&value, &value_bits, sizeof value);
    memcpy(&requested, &e->value_bits, sizeof requested);
    FUZZ_CHECK(operation == e->operation);
    FUZZ_CHECK(frame->data[1] == e->parameter);
    FUZZ_CHECK((frame->data[6] & 0x0fu) == e->counter);
    FUZZ_CHECK(result <= CAN_CONFIG_RESULT_BAD_REQUEST);
    bool unchanged = memcmp(&e->before, &e->after, sizeof e->before) == 0;
    bool echoed = isnan(requested) ? isnan(value) : value_bits == e->value_bits;

    switch (operation) {
        case CAN_CONFIG_OP_READ:
            FUZZ_CHECK(unchanged);
            if (valid_parameter(e->parameter)) {
                FUZZ_CHECK(result == CAN_CONFIG_RESULT_OK);
                FUZZ_CHECK(value_bits == bits_of(settings_value(&e->before, e->parameter)));
            } else {
                FUZZ_CHECK(result == CAN_CONFIG_RESULT_UNKNOWN_PARAMETER && echoed);
            }
            break;
        case CAN_CONFIG_OP_WRITE: {
            if (!valid_parameter(e->parameter)) {
                FUZZ_CHECK(unchanged && result == CAN_CONFIG_RESULT_UNKNOWN_PARAMETER && echoed);
                break;
            }
            /* The DBC's range; the parameters before the positions take no negative value. */
            float lowest = e->parameter <= CAN_CONFIG_PARAM_POSE_FAULT ? 0.0f : -60000.0f;
            if (!(requested >= lowest && requested <= 60000.0f)) {
                FUZZ_CHECK(unchanged && result == CAN_CONFIG_RESULT_OUT_OF_RANGE && echoed);
                break;
            }
            app_settings_t candidate = e->before;
            app_settings_error_t error = app_settings_set(&candidate, e->parameter, requested);
            if (result == CAN_CONFIG_RESULT_OK) {
                FUZZ_CHECK(error == APP_SETTINGS_OK);
                FUZZ_CHECK(memcmp(&candidate, &e->after, sizeof candidate) == 0);
                FUZZ_CHECK(settings_value(&e->after, e->parameter) == requested);
            } else {
                FUZZ_CHECK(unchanged);
                FUZZ_CHECK(result == CAN_CONFIG_RESULT_OUT_OF_RANGE ||
                           (result == CAN_CONFIG_RESULT_UNKNOWN_PARAMETER &&
                            error == APP_SETTINGS_ERROR_UNKNOWN_PARAMETER));
            }
            /* The answer carries the value now in force. */
            FUZZ_CHECK(value_bits == bits_of(settings_value(&e->after, e->parameter)));
            break;
        }
        case CAN_CONFIG_OP_SAVE_TO_FLASH: {
            /* Never an erase stall while a patient is tracked; the board may refuse at other
         * times too (it rations erases). */
            bool tracked = e->state == APP_STATE_INITIALISING || e->state == APP_STATE_TRACKING;
            FUZZ_CHECK(unchanged && echoed);
            FUZZ_CHECK(!tracked || result == CAN_CONFIG_RESULT_BUSY);
            FUZZ_CHECK((result == CAN_CONFIG_RESULT_OK) == e->saved);
            FUZZ_CHECK((result == CAN_CONFIG_RESULT_STORAGE_ERROR) == e->storage_error);
            FUZZ_CHECK(result == CAN_CONFIG_RESULT_OK || result == CAN_CONFIG_RESULT_BUSY ||
                       result == CAN_CONFIG_RESULT_STORAGE_ERROR);
            break;
        }
        case CAN_CONFIG_OP_RESET_FILTER:
            FUZZ_CHECK(unchanged && echoed && result == CAN_CONFIG_RESULT_OK);
            break;
        case CAN_CONFIG_OP_RESTORE_DEFAULTS:
            FUZZ_CHECK(echoed && result == CAN_CONFIG_RESULT_OK);
            FUZZ_CHECK(memcmp(&e->after, &defaults, sizeof defaults) == 0);
            break;
        default:
            FUZZ_CHECK(unchanged && echoed && result == CAN_CONFIG_RESULT_BAD_REQUEST);
            break;
    }
}

/* A response on the bus is the oldest owed one; those queued before it and not sent were
 * lost, which tx_dropped must have counted. */
static void sent_response(const hal_can_frame_t *frame)
{
    for (;;) {
        FUZZ_CHECK(d.owed_count > 0u); /* no answer without a request */
        const owed_t *o = &d.owed[d.owed_head];
        d.owed_head = (d.owed_head + 1u) % OWED_MAX;
        d.owed_count--;
        if (memcmp(&o->frame, frame, sizeof *frame) == 0) {
            return;
        }
        FUZZ_CHECK(d.loop.counters.tx_dropped > o->dropped_mark);
    }
}

static void check_sent(void)
{
    for (uint32_t i = 0; i < fake_board.tx_count; i++) {
        const hal_can_frame_t *f = &fake_board.tx[i];
        FUZZ_CHECK(f->dlc == CAN_FRAME_DLC);
        FUZZ_CHECK(can_frame_crc_ok(f));
        bool posture = f->id >= 0x180u && f->id <= 0x184u;
        bool status = f->id >= 0x190u && f->id <= 0x192u;
        FUZZ_CHECK(posture || status || f->id == CONFIG_LINK_RESPONSE_ID);
        if (f->id == 0x184u) {
            FUZZ_CHECK((f->data[4] & 0x0fu) <= APP_STATE_FAULT);
        }
        if (f->id == CONFIG_LINK_RESPONSE_ID) {
            sent_response(f);
        }
    }
    /* Checked: forget them, so the fake's log never fills. */
    fake_board.tx_count = 0;
}

/* The answers still owed are the ones in the transmit queue, in the same order; those that
 * left the queue unsent were lost and counted. */
static void check_owed(void)
{
    uint32_t queued = 0;
    for (uint32_t k = 0; k < d.loop.tx_count; k++) {
        queued +=
            d.loop.tx_queue[(d.loop.tx_head + k) % APP_LOOP_TX_QUEUE].id == CONFIG_LINK_RESPONSE_ID;
    }
    for (; d.owed_count > queued; d.owed_count--, d.owed_head = (d.owed_head + 1u) % OWED_MAX) {
        FUZZ_CHECK(d.loop.counters.tx_dropped > d.owed[d.owed_head].dropped_mark);
    }
    FUZZ_CHECK(d.owed_count == queued); /* no answer in the queue that nobody asked for */
    uint32_t i = 0;
    for (uint32_t k = 0; k < d.loop.tx_count; k++) {
        const hal_can_frame_t *f = &d.loop.tx_queue[(d.loop.tx_head + k) % APP_LOOP_TX_QUEUE];
        if (f->id == CONFIG_LINK_RESPONSE_ID) {
            const owed_t *o = &d.owed[(d.owed_head + i++) % OWED_MAX];
            FUZZ_CHECK(memcmp(&o->frame, f, sizeof *f) == 0);
        }
    }
}

static void check_loop(void)
{
    check_sent();
    check_owed();
    FUZZ_CHECK(d.loop.tx_count <= APP_LOOP_TX_QUEUE);
    FUZZ_CHECK(app_settings_validate(&d.loop.app.settings) == APP_SETTINGS_OK);
    FUZZ_CHECK(d.loop.app.state <= APP_STATE_FAULT);
    FUZZ_CHECK(d.loop.last.state <= APP_STATE_FAULT);
    FUZZ_CHECK(finite_output(&d.loop.last.output));
    FUZZ_CHECK(finite_output(&d.loop.app.last_output));
}

/* ---------------------------------------------------------------------------------------
 * Starts */

static void fresh(bool clock_fails, bool watchdog_reset)
{
    fake_board_reset();
    fake_storage_reset();
    memset(&d, 0, sizeof d);
    d.room = 3u;
    d.clock_fails = clock_fails;
    fake_board.board_init_result = clock_fails ? HAL_ERROR_HARDWARE : HAL_OK;
    fake_board.watchdog_caused_reset = watchdog_reset;
}

static void boot_from_record(void)
{
    app_settings_t stored = defaults;
    stored.upper_arm_m = 0.31f;
    stored.posture_rate_hz = 50u;
    stored.pose_fault_ms = 1000u;
    FUZZ_CHECK(app_settings_validate(&stored) == APP_SETTINGS_OK);
    settings_store_t store;
    app_settings_t ignored;
    (void)settings_store_load(&store, &ignored);
    FUZZ_CHECK(settings_store_save(&store, &stored) == SETTINGS_SAVE_OK);
    d.saved_valid = true;
    d.saved = stored;
}

/* A board a second past its first pose, tracking: built once, copied for each input. */
static void start_tracking(void)
{
    if (!snapshot_ready) {
        fresh(false, false);
        (void)app_loop_boot(&d.loop);
        for (uint32_t i = 0; i < WARMUP_MS; i++) {
            d.time_us += 1000u;
            send_poses(0u, 0u);
            fake_board.frame = (hal_adc_frame_t){.sequence = ++d.sequence, .time_us = d.time_us};
            test_adc_encode(&arm.reading, APP_LOOP_OVERSAMPLE, d.sequence & 1u,
                            fake_board.frame.sums);
            fake_board.frame_pending = true;
            poll();
            poll();
            fake_board.tx_count = 0;
        }
        FUZZ_CHECK(d.loop.app.state == APP_STATE_TRACKING);
        snapshot_driver = d;
        snapshot_board = fake_board;
        snapshot_storage = fake_storage;
        snapshot_ready = true;
    }
    d = snapshot_driver;
    fake_board = snapshot_board;
    fake_storage = snapshot_storage;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    setup_once();
    fuzz_input_t in = {data, size, 0};
    uint8_t start = fuzz_u8(&in);
    uint8_t failures = fuzz_u8(&in);
    uint8_t torn = fuzz_u8(&in);

    if ((start & 3u) == 3u) {
        start_tracking();
    } else {
        fresh((start & 4u) != 0u, (start & 8u) != 0u);
        if ((start & 3u) == 2u) {
            boot_from_record();
        }
        FUZZ_CHECK(app_loop_boot(&d.loop) ==
                   (d.clock_fails ? APP_LOOP_BOOT_CLOCK : APP_LOOP_BOOT_OK));
        FUZZ_CHECK(d.loop.settings_source ==
                   (d.saved_valid ? SETTINGS_SOURCE_FLASH : SETTINGS_SOURCE_DEFAULTS_EMPTY));
    }
    /* Injected after boot: they hit the saves the requests ask for. */
    fake_storage.fail_erase_in = failures & 0x0fu;
    fake_storage.fail_write_in = failures >> 4;
    fake_storage.torn_bytes = torn;
    check_loop();

    for (unsigned n = 0; n < EVENTS_MAX && fuzz_more(&in); n++) {
        uint8_t kind = fuzz_u8(&in);
        uint8_t modifiers = kind >> 4;
        switch (kind & 0x0fu) {
            case 0:
            case 1:
            case 2:
            case 3:
            case 4:
            case 5:
                config_request(&in, modifiers);
                break;
            case 6:
            case 7: {
                uint8_t flags = fuzz_u8(&in);
                uint8_t corruption = fuzz_u8(&in);
                send_poses(flags, corruption);
                poll();
                FUZZ_CHECK(fake_board.rx_count == 0u);
                break;
            }
            case 8:
            case 9:
            case 10:
            case 11:
                adc_frames(&in, modifiers);
                break;
            case 12:
                any_frame(&in, modifiers);
                break;
            case 13: {
                uint32_t ms = fuzz_u8(&in);
                ms |= (uint32_t)fuzz_u8(&in) << 8;
                d.time_us += (uint64_t)ms * 1000u;
                break;
            }
            case 14: {
                uint8_t bus = fuzz_u8(&in);
                d.room = bus % 5u;
                fake_board.can_status.error_passive = (bus & 0x08u) != 0u;
                fake_board.can_status.bus_off_events += (bus >> 4) & 1u;
                poll();
                break;
            }
            default:
                reboot();
                break;
        }
        check_loop();
    }
    /* A free bus at the end: every owed response must come out. */
    d.room = 3u;
    for (unsigned i = 0; i < APP_LOOP_TX_QUEUE && d.loop.tx_count > 0u; i++) {
        poll();
        check_sent();
    }
    FUZZ_CHECK(d.loop.tx_count == 0u);
    check_owed(); /* every answer was sent, or lost and counted */
    return 0;
}
