/* hal_sampling.h on the host: the session's rows as ADC frames, released by the pacing
 * rule of host_hal.h. A frame is released only when the previous one was taken, so none is
 * ever lost: the replay has no deadline to miss. */
#include <string.h>

#include "hal_sampling.h"
#include "hal_time.h"
#include "host_hal.h"

/* Frames released by the silence rule follow each other this far apart in real time. */
#define SILENT_PERIOD_US 1000u

static struct {
    session_reader_t *reader;
    host_pacing_t pacing;
    bool started;
    bool have_next; /* the next row is read and not released */
    session_row_t next;
    bool have_pending; /* released, not taken */
    hal_adc_frame_t pending;
    bool failed;
    char message[HOST_ERROR_MAX];
    uint64_t first_time_us;
    host_pacing_counts_t counts;
    /* live pacing */
    const uint32_t *poses;
    uint32_t poses_at_release;
    uint32_t poses_seen;
    bool any_pose;
    uint64_t start_real_us;
    uint64_t last_pose_real_us;
    uint64_t last_release_real_us;
} s;

static void read_next(void)
{
    session_status_t status = session_reader_next(s.reader, &s.next);
    s.have_next = status == SESSION_OK;
    if (status == SESSION_ERROR) {
        s.failed = true;
        (void)snprintf(s.message, sizeof s.message, "%s", session_reader_error(s.reader)->message);
    }
}

bool host_sampling_open(session_reader_t *reader, const host_pacing_t *pacing,
                        char error[HOST_ERROR_MAX])
{
    memset(&s, 0, sizeof s);
    s.reader = reader;
    s.pacing = *pacing;
    read_next();
    if (s.failed) {
        (void)snprintf(error, HOST_ERROR_MAX, "%s", s.message);
        return false;
    }
    s.first_time_us = s.have_next ? s.next.time_us : 0u;
    host_clock_set(s.first_time_us);
    return true;
}

void host_sampling_watch_poses(const uint32_t *poses_received)
{
    s.poses = poses_received;
    s.poses_at_release = *poses_received;
    s.poses_seen = *poses_received;
}

uint64_t host_sampling_first_time_us(void)
{
    return s.first_time_us;
}

bool host_sampling_finished(void)
{
    return !s.have_next && !s.have_pending;
}

bool host_sampling_failed(const char **message)
{
    *message = s.message;
    return s.failed;
}

int64_t host_sampling_horizon_us(void)
{
    /* Row times are below 2^53 us (replay_frame.h): they fit. */
    return s.have_next ? (int64_t)s.next.time_us : INT64_MIN;
}

static bool pose_pending(void)
{
    return s.poses != NULL && *s.poses != s.poses_at_release;
}

static uint64_t live_observe(void)
{
    uint64_t now = host_real_us();
    if (s.poses != NULL && *s.poses != s.poses_seen) {
        s.poses_seen = *s.poses;
        s.any_pose = true;
        s.last_pose_real_us = now;
    }
    return now;
}

/* Live: the real time from which the silence rule releases frames. */
static uint64_t silent_release_at(void)
{
    uint64_t silent_from = s.any_pose
                               ? s.last_pose_real_us + (uint64_t)s.pacing.pace_timeout_ms * 1000u
                               : s.start_real_us + (uint64_t)s.pacing.start_timeout_ms * 1000u;
    uint64_t period_end = s.last_release_real_us + SILENT_PERIOD_US;
    return s.counts.released > 0u && period_end > silent_from ? period_end : silent_from;
}

bool host_sampling_rx_open(void)
{
    if (s.pacing.mode == HOST_PACE_LIVE) {
        (void)live_observe();
        /* The pose just completed belongs to the next frame; what follows it waits. */
        return s.have_next && !pose_pending();
    }
    return s.have_next;
}

uint64_t host_sampling_wait_us(void)
{
    if (s.pacing.mode != HOST_PACE_LIVE || !s.have_next) {
        return UINT64_MAX;
    }
    uint64_t now = live_observe();
    if (pose_pending()) {
        return 0u;
    }
    uint64_t at = silent_release_at();
    return at > now ? at - now : 0u;
}

static bool release_due(void)
{
    if (s.pacing.mode == HOST_PACE_LOG) {
        return !host_can_input_waiting((int64_t)s.next.time_us);
    }
    uint64_t now = live_observe();
    if (pose_pending()) {
        s.counts.on_pose++;
        return true;
    }
    if (now >= silent_release_at()) {
        s.counts.on_timeout++;
        return true;
    }
    return false;
}

static void try_release(void)
{
    if (!s.have_next || s.failed || !release_due()) {
        return;
    }
    memcpy(s.pending.sums, s.next.adc, sizeof s.pending.sums);
    /* As the board's counter: from 1, wrapping after 2^32 frames. */
    s.pending.sequence = s.counts.released + 1u;
    s.pending.time_us = s.next.time_us;
    s.have_pending = true;
    s.counts.released++;
    host_clock_set(s.next.time_us);
    host_watchdog_check(s.next.time_us);
    if (s.poses != NULL) {
        s.poses_at_release = *s.poses;
    }
    if (s.pacing.mode == HOST_PACE_LIVE) {
        s.last_release_real_us = host_real_us();
    }
    read_next();
}

hal_status_t hal_sampling_start(uint32_t frame_rate_hz, uint32_t oversample)
{
    if (frame_rate_hz == 0u || oversample < 1u || oversample > HAL_MAX_OVERSAMPLE) {
        return HAL_ERROR_ARGUMENT;
    }
    s.started = true;
    s.start_real_us = host_real_us();
    return HAL_OK;
}

void hal_sampling_stop(void)
{
    s.started = false;
}

bool hal_sampling_take(hal_adc_frame_t *frame)
{
    if (!s.started) {
        return false;
    }
    if (!s.have_pending) {
        try_release();
    }
    if (!s.have_pending) {
        return false;
    }
    *frame = s.pending;
    s.have_pending = false;
    return true;
}

uint32_t hal_sampling_overruns(void)
{
    return 0u;
}

host_pacing_counts_t host_sampling_counts(void)
{
    return s.counts;
}
