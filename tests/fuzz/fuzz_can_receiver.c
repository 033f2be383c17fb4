/* Fuzz target: every frame the board can receive, through can_receiver_process.
 *
 * Input: one header byte, then up to FRAMES_MAX records of 11 bytes:
 *   [0] selector: bits 0..3 pick the identifier, bits 4..5 == 3 leave the CRC byte as
 *       given (otherwise the frame is sealed, so that most frames get past the CRC and
 *       exercise counters, ranges and pairing), bits 6..7 == 3 signal a pose timeout first
 *   [1] identifier detail (see frame_id)
 *   [2] DLC, any value 0..255
 *   [3..10] the 8 data bytes
 * Header bit 0 starts the reject counters just below UINT32_MAX, so that saturation is
 * reached within a short input.
 *
 * Checked after every frame: the outputs against a model of the protocol written from the
 * headers (guard order, counter channels, range checks, pairing), the returned pose's
 * physical sanity, untouched outputs when nothing is returned, counters that never fall;
 * then the whole input again on a fresh receiver must give the same trail. */
#include <math.h>
#include <stdbool.h>
#include <string.h>

#include "can_crc8.h"
#include "can_frame_guard.h"
#include "can_receiver.h"
#include "config_link.h"
#include "fuzz_target.h"
#include "hand_pose_link.h"

#define FRAMES_MAX 256u
#define RECORD_BYTES 11u
#define WRIST_LSB_M 5e-5
#define WRIST_LIMIT_M 1.63835
#define QUAT_FULL 32767.0

typedef struct {
    uint32_t id;
    uint8_t max_step;
    bool synced;
    uint8_t last;
} model_channel_t;

typedef struct {
    model_channel_t wrist, orientation, config;
    hand_pose_half_t pending;
    uint8_t pending_counter;
    int16_t pending_wrist[3];
    int16_t pending_quat[3];
    uint32_t counts[CAN_REJECT_COUNT];
} model_t;

/* What one frame did, for the determinism replay. */
typedef struct {
    can_receiver_event_t event;
    hand_pose_t pose;
    can_config_request_t request;
    uint32_t counts[CAN_REJECT_COUNT];
} outcome_t;

static outcome_t trail[FRAMES_MAX];

static uint32_t frame_id(uint8_t selector, uint8_t detail)
{
    static const uint32_t accepted[3] = {HAND_POSE_LINK_WRIST_ID, HAND_POSE_LINK_ORIENTATION_ID,
                                         CONFIG_LINK_REQUEST_ID};
    unsigned pick = selector & 0x0fu;
    if (pick < 5u) {
        return HAND_POSE_LINK_WRIST_ID;
    }
    if (pick < 10u) {
        return HAND_POSE_LINK_ORIENTATION_ID;
    }
    if (pick < 13u) {
        return CONFIG_LINK_REQUEST_ID;
    }
    if (pick == 13u) { /* any 11-bit identifier */
        return (((uint32_t)detail << 3) | (uint32_t)(selector >> 5)) & HAL_CAN_STANDARD_ID_MASK;
    }
    if (pick == 14u) { /* an accepted identifier with bits above the 11 set: must not alias */
        return accepted[detail % 3u] | ((uint32_t)(detail | 1u) << 11);
    }
    return UINT32_MAX - detail;
}

static void model_add(model_t *m, can_reject_t reason)
{
    if (reason != CAN_REJECT_NONE && m->counts[reason] < UINT32_MAX) {
        m->counts[reason]++;
    }
}

/* can_frame_guard.h: identifier, DLC, CRC, then the counter step. */
static can_reject_t model_guard(model_channel_t *c, const hal_can_frame_t *f)
{
    if (f->id != c->id) {
        return CAN_REJECT_UNKNOWN_ID;
    }
    if (f->dlc != 8u) {
        return CAN_REJECT_BAD_DLC;
    }
    if (can_crc8_frame(f->id, f->data) != f->data[7]) {
        return CAN_REJECT_BAD_CRC;
    }
    uint8_t counter = f->data[6] & 0x0fu;
    if (!c->synced) {
        c->synced = true;
        c->last = counter;
        return CAN_REJECT_NONE;
    }
    unsigned step = (counter - c->last + 16u) % 16u;
    if (step == 0u) {
        return CAN_REJECT_COUNTER_REPEATED;
    }
    c->last = counter;
    return step > c->max_step ? CAN_REJECT_COUNTER_JUMP : CAN_REJECT_NONE;
}

static int16_t raw16(const uint8_t *p)
{
    return (int16_t)(uint16_t)(p[0] | (p[1] << 8));
}

static void check_pose(const hand_pose_t *pose, const model_t *m)
{
    const float w[3] = {pose->wrist_m.x, pose->wrist_m.y, pose->wrist_m.z};
    for (int i = 0; i < 3; i++) {
        FUZZ_CHECK(isfinite(w[i]));
        FUZZ_CHECK(fabs((double)w[i]) <= WRIST_LIMIT_M + 1e-6);
        FUZZ_CHECK(fabs((double)w[i] - m->pending_wrist[i] * WRIST_LSB_M) <= 1e-6);
    }
    const quat_t q = pose->hand;
    FUZZ_CHECK(isfinite(q.w) && isfinite(q.x) && isfinite(q.y) && isfinite(q.z));
    FUZZ_CHECK(q.w >= 0.0f);
    const double c[4] = {(double)q.w, (double)q.x, (double)q.y, (double)q.z};
    double norm = sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2] + c[3] * c[3]);
    FUZZ_CHECK(fabs(norm - 1.0) <= 1e-5);
    /* The vector part is the raw components over 32767, or renormalised past unit length. */
    double sum = 0.0;
    for (int i = 0; i < 3; i++) {
        sum += (double)m->pending_quat[i] * m->pending_quat[i];
    }
    double scale = sum <= QUAT_FULL * QUAT_FULL ? QUAT_FULL : sqrt(sum);
    const float v[3] = {q.x, q.y, q.z};
    for (int i = 0; i < 3; i++) {
        FUZZ_CHECK(fabs((double)v[i] - m->pending_quat[i] / scale) <= 1e-6);
    }
}

/* hand_pose_link.h's checks and pairing. Returns true when a pose is due. */
static bool model_hand_pose(model_t *m, const hal_can_frame_t *f)
{
    bool wrist = f->id == HAND_POSE_LINK_WRIST_ID;
    can_reject_t reject = model_guard(wrist ? &m->wrist : &m->orientation, f);
    int16_t r[3] = {raw16(&f->data[0]), raw16(&f->data[2]), raw16(&f->data[4])};
    if (reject == CAN_REJECT_NONE) {
        for (int i = 0; i < 3; i++) {
            if (r[i] == INT16_MIN) {
                reject = CAN_REJECT_OUT_OF_RANGE;
            }
        }
    }
    if (reject == CAN_REJECT_NONE && !wrist) {
        int64_t sum = (int64_t)r[0] * r[0] + (int64_t)r[1] * r[1] + (int64_t)r[2] * r[2];
        if (sum > 32767LL * 32767LL + HAND_POSE_LINK_QUAT_TOLERANCE) {
            reject = CAN_REJECT_OUT_OF_RANGE;
        }
    }
    model_add(m, reject);
    if (reject != CAN_REJECT_NONE) {
        return false;
    }
    hand_pose_half_t half = wrist ? HAND_POSE_HALF_WRIST : HAND_POSE_HALF_ORIENTATION;
    uint8_t counter = f->data[6] & 0x0fu;
    bool pairs =
        m->pending != HAND_POSE_HALF_NONE && m->pending != half && m->pending_counter == counter;
    if (!pairs && m->pending != HAND_POSE_HALF_NONE) {
        model_add(m, CAN_REJECT_ORPHAN_HALF);
    }
    memcpy(wrist ? m->pending_wrist : m->pending_quat, r, sizeof r);
    m->pending = pairs ? HAND_POSE_HALF_NONE : half;
    m->pending_counter = counter;
    return pairs;
}

static void check_request(const can_config_request_t *req, const hal_can_frame_t *f)
{
    FUZZ_CHECK(req->operation == (f->data[0] & 0x0fu));
    FUZZ_CHECK(req->parameter_id == f->data[1]);
    FUZZ_CHECK(req->counter == (f->data[6] & 0x0fu) && req->counter <= 15u);
    uint32_t bits = (uint32_t)f->data[2] | (uint32_t)f->data[3] << 8 | (uint32_t)f->data[4] << 16 |
                    (uint32_t)f->data[5] << 24;
    float sent;
    memcpy(&sent, &bits, sizeof sent);
    uint32_t got_bits;
    memcpy(&got_bits, &req->value, sizeof got_bits);
    /* The value is passed on as received, bit for bit (a NaN may at most be quietened). */
    FUZZ_CHECK(isnan(sent) ? isnan(req->value) : got_bits == bits);
    uint8_t expected = CAN_CONFIG_RESULT_OK;
    bool addressed = req->operation <= CAN_CONFIG_OP_WRITE;
    /* Positions take negative values; the parameters before them do not. */
    float lowest = req->parameter_id <= CAN_CONFIG_PARAM_POSE_FAULT ? 0.0f : -60000.0f;
    if (req->operation > CAN_CONFIG_OP_REJECT_CALIBRATION) {
        expected = CAN_CONFIG_RESULT_BAD_REQUEST;
    } else if (addressed && (req->parameter_id == CAN_CONFIG_PARAM_NONE ||
                             req->parameter_id >= CAN_CONFIG_PARAM_COUNT)) {
        expected = CAN_CONFIG_RESULT_UNKNOWN_PARAMETER;
    } else if (req->operation == CAN_CONFIG_OP_WRITE && !(sent >= lowest && sent <= 60000.0f)) {
        expected = CAN_CONFIG_RESULT_OUT_OF_RANGE;
    }
    FUZZ_CHECK(req->result == expected);
    if (req->result == CAN_CONFIG_RESULT_OK && req->operation == CAN_CONFIG_OP_WRITE) {
        FUZZ_CHECK(isfinite(req->value));
    }
}

/* One pass over the input; the trail is written on the first and compared on the second. */
static void run(const uint8_t *data, size_t size, bool record)
{
    fuzz_input_t in = {data, size, 0};
    uint8_t header = fuzz_u8(&in);
    can_receiver_t rx;
    memset(&rx, 0, sizeof rx);
    can_receiver_init(&rx);
    model_t m;
    memset(&m, 0, sizeof m);
    m.wrist = (model_channel_t){HAND_POSE_LINK_WRIST_ID, HAND_POSE_LINK_MAX_COUNTER_STEP, false, 0};
    m.orientation =
        (model_channel_t){HAND_POSE_LINK_ORIENTATION_ID, HAND_POSE_LINK_MAX_COUNTER_STEP, false, 0};
    m.config = (model_channel_t){CONFIG_LINK_REQUEST_ID, CONFIG_LINK_MAX_COUNTER_STEP, false, 0};
    for (unsigned i = 0; i < CAN_REJECT_COUNT; i++) {
        FUZZ_CHECK(rx.rejects.count[i] == 0u);
    }
    if (header & 1u) {
        for (unsigned i = CAN_REJECT_NONE + 1u; i < CAN_REJECT_COUNT; i++) {
            rx.rejects.count[i] = m.counts[i] = UINT32_MAX - ((header >> 1) & 3u);
        }
    }

    for (unsigned n = 0; n < FRAMES_MAX && fuzz_more(&in); n++) {
        uint8_t selector = fuzz_u8(&in);
        uint8_t detail = fuzz_u8(&in);
        hal_can_frame_t frame = {.id = frame_id(selector, detail), .dlc = fuzz_u8(&in)};
        for (unsigned b = 0; b < HAL_CAN_MAX_DLC; b++) {
            frame.data[b] = fuzz_u8(&in);
        }
        if ((selector & 0x30u) != 0x30u) {
            can_frame_seal(&frame);
        }
        const hal_can_frame_t sent = frame;
        const can_reject_counters_t before = rx.rejects;

        if ((selector & 0xc0u) == 0xc0u) {
            can_receiver_pose_timeout(&rx);
            if (m.pending != HAND_POSE_HALF_NONE) {
                model_add(&m, CAN_REJECT_ORPHAN_HALF);
            }
            m.pending = HAND_POSE_HALF_NONE;
            m.wrist.synced = m.orientation.synced = false;
        }

        hand_pose_t pose, pose_sentinel;
        can_config_request_t request, request_sentinel;
        memset(&pose, 0xa5, sizeof pose);
        memset(&request, 0x5a, sizeof request);
        pose_sentinel = pose;
        request_sentinel = request;
        can_receiver_event_t event = can_receiver_process(&rx, &frame, &pose, &request);
        FUZZ_CHECK(memcmp(&frame, &sent, sizeof frame) == 0);

        can_receiver_event_t expected = CAN_RECEIVER_NOTHING;
        if (frame.id == HAND_POSE_LINK_WRIST_ID || frame.id == HAND_POSE_LINK_ORIENTATION_ID) {
            if (model_hand_pose(&m, &frame)) {
                expected = CAN_RECEIVER_HAND_POSE;
            }
        } else if (frame.id == CONFIG_LINK_REQUEST_ID) {
            can_reject_t reject = model_guard(&m.config, &frame);
            model_add(&m, reject);
            if (reject == CAN_REJECT_NONE) {
                expected = CAN_RECEIVER_CONFIG_REQUEST;
            }
        } else {
            model_add(&m, CAN_REJECT_UNKNOWN_ID);
        }
        FUZZ_CHECK(event == expected);

        if (event == CAN_RECEIVER_HAND_POSE) {
            FUZZ_CHECK(pose.counter == (frame.data[6] & 0x0fu));
            check_pose(&pose, &m);
        } else {
            FUZZ_CHECK(memcmp(&pose, &pose_sentinel, sizeof pose) == 0);
        }
        if (event == CAN_RECEIVER_CONFIG_REQUEST) {
            check_request(&request, &frame);
        } else {
            FUZZ_CHECK(memcmp(&request, &request_sentinel, sizeof request) == 0);
        }

        /* A frame costs at most its own reject and one orphan (two with a timeout). */
        uint32_t added = 0;
        for (unsigned i = 0; i < CAN_REJECT_COUNT; i++) {
            FUZZ_CHECK(rx.rejects.count[i] >= before.count[i]);
            FUZZ_CHECK(rx.rejects.count[i] == m.counts[i]);
            added += rx.rejects.count[i] - before.count[i];
        }
        FUZZ_CHECK(rx.rejects.count[CAN_REJECT_NONE] == 0u);
        FUZZ_CHECK(added <= 3u);
        /* A frame that was taken is no dropped frame. */
        if (event != CAN_RECEIVER_NOTHING) {
            FUZZ_CHECK(can_reject_counters_frames(&rx.rejects) ==
                       can_reject_counters_frames(&before));
        }

        outcome_t now;
        memset(&now, 0, sizeof now);
        now.event = event;
        if (event == CAN_RECEIVER_HAND_POSE) {
            now.pose.wrist_m = pose.wrist_m;
            now.pose.hand = pose.hand;
            now.pose.counter = pose.counter;
        }
        if (event == CAN_RECEIVER_CONFIG_REQUEST) {
            now.request.operation = request.operation;
            now.request.parameter_id = request.parameter_id;
            now.request.value = request.value;
            now.request.counter = request.counter;
            now.request.result = request.result;
        }
        memcpy(now.counts, rx.rejects.count, sizeof now.counts);
        if (record) {
            trail[n] = now;
        } else {
            FUZZ_CHECK(memcmp(&trail[n], &now, sizeof now) == 0);
        }
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    run(data, size, true);
    run(data, size, false);
    return 0;
}
