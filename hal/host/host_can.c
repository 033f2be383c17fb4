/* hal_can.h on the host: the calls go to the backend chosen at run time (candump log files
 * or a SocketCAN socket, host_hal.h); the acceptance filters, the bus status and its error
 * frame mapping are the same for both, so that a log with error frames in it exercises
 * what a live bus would. */
#include <stdio.h>
#include <string.h>

#include "hal_can.h"
#include "hal_time.h"
#include "host_hal.h"
#include "sim_text.h"

/* linux/can/error.h, repeated so that the log backend needs no Linux header: the values
 * are the kernel's ABI. */
#define ERR_TX_TIMEOUT 0x001u
#define ERR_CRTL 0x004u
#define ERR_BUSOFF 0x040u
#define ERR_RESTARTED 0x100u
#define ERR_CNT 0x200u
#define ERR_CRTL_RX_OVERFLOW 0x01u
#define ERR_CRTL_RX_WARNING 0x04u
#define ERR_CRTL_TX_WARNING 0x08u
#define ERR_CRTL_RX_PASSIVE 0x10u
#define ERR_CRTL_TX_PASSIVE 0x20u
#define ERR_CRTL_ACTIVE 0x40u

static const host_can_backend_t *backend;
static void *backend_context;
static hal_can_filter_t filters[HAL_CAN_MAX_FILTERS];
static uint32_t filter_count;
static bool started;
static bool tx_blocked;
static host_can_counts_t counts;
static hal_can_status_t status;
static char report_name[HOST_CAN_IFACE_TEXT_MAX] = "can";
static bool report_quiet;

void host_can_select(const host_can_backend_t *selected, void *context)
{
    backend = selected;
    backend_context = context;
}

bool host_can_input_waiting(int64_t until_us)
{
    return started && backend != NULL && backend->input_waiting != NULL &&
           backend->input_waiting(backend_context, until_us);
}

void host_can_wait(uint64_t timeout_us, bool want_tx)
{
    if (backend != NULL && backend->wait != NULL) {
        backend->wait(backend_context, timeout_us, want_tx && tx_blocked);
    }
}

bool host_can_tx_blocked(void)
{
    return tx_blocked;
}

host_can_counts_t *host_can_counts(void)
{
    return &counts;
}

hal_can_status_t *host_can_status(void)
{
    return &status;
}

void host_can_set_reporting(const char *name, bool quiet)
{
    (void)sim_text_escape_string(report_name, sizeof report_name, name);
    report_quiet = quiet;
}

bool host_can_accepts(uint32_t id)
{
    for (uint32_t i = 0; i < filter_count; i++) {
        if ((id & filters[i].mask) == (filters[i].id & filters[i].mask)) {
            return true;
        }
    }
    return false;
}

static void report(const char *what)
{
    if (!report_quiet) {
        fprintf(stderr, "armpose-sim: CAN %s: %s (t=%.6f s)\n", report_name, what,
                (double)hal_time_us() * 1e-6);
    }
}

void host_can_error_frame(uint32_t error_class, const uint8_t data[8])
{
    counts.error_frames = counts.error_frames < UINT32_MAX ? counts.error_frames + 1u : UINT32_MAX;
    if (error_class & ERR_BUSOFF) {
        if (!status.bus_off) {
            status.bus_off_events++;
            report("bus-off");
        }
        status.bus_off = true;
    }
    if (error_class & ERR_RESTARTED) {
        /* A restart clears the error counters: the controller is error-active again. */
        if (status.bus_off || status.error_passive) {
            report("restarted, error-active");
        }
        status.bus_off = false;
        status.error_passive = false;
    }
    if (error_class & ERR_CRTL) {
        uint8_t crtl = data[1];
        if (crtl & ERR_CRTL_RX_OVERFLOW) {
            status.rx_overruns++;
            report("controller receive overflow");
        }
        bool passive = (crtl & (ERR_CRTL_RX_PASSIVE | ERR_CRTL_TX_PASSIVE)) != 0u;
        bool below = (crtl & (ERR_CRTL_ACTIVE | ERR_CRTL_RX_WARNING | ERR_CRTL_TX_WARNING)) != 0u;
        if (passive && !status.error_passive) {
            report("error-passive");
            status.error_passive = true;
        } else if (!passive && below && status.error_passive) {
            report(crtl & ERR_CRTL_ACTIVE ? "error-active" : "error-warning");
            status.error_passive = false;
        }
    }
    /* Drivers fill the counters into bytes 6 and 7 of controller reports; newer kernels
     * say so with CAN_ERR_CNT. */
    if (error_class & (ERR_CNT | ERR_CRTL)) {
        status.tx_error_count = data[6];
        status.rx_error_count = data[7];
    }
    if (error_class & ERR_TX_TIMEOUT) {
        report("transmit timeout");
    }
}

hal_status_t hal_can_start(uint32_t bitrate, const hal_can_filter_t *given, uint32_t count)
{
    /* The bit rate belongs to the interface (ip link ... bitrate), not to a raw socket. */
    (void)bitrate;
    if (given == NULL || count < 1u || count > HAL_CAN_MAX_FILTERS) {
        return HAL_ERROR_ARGUMENT;
    }
    for (uint32_t i = 0; i < count; i++) {
        if (given[i].id > HAL_CAN_STANDARD_ID_MASK || given[i].mask > HAL_CAN_STANDARD_ID_MASK) {
            return HAL_ERROR_ARGUMENT;
        }
    }
    memcpy(filters, given, count * sizeof given[0]);
    filter_count = count;
    if (backend == NULL) {
        return HAL_ERROR_HARDWARE;
    }
    hal_status_t result = backend->start(backend_context, filters, filter_count);
    started = result == HAL_OK;
    return result;
}

hal_status_t hal_can_transmit(const hal_can_frame_t *frame)
{
    if (!started || frame == NULL) {
        return HAL_ERROR_HARDWARE;
    }
    if (frame->id > HAL_CAN_STANDARD_ID_MASK || frame->dlc > HAL_CAN_MAX_DLC) {
        return HAL_ERROR_ARGUMENT;
    }
    hal_status_t result = backend->transmit(backend_context, frame);
    tx_blocked = result == HAL_ERROR_BUSY;
    if (result == HAL_OK) {
        counts.transmitted++;
    } else if (result == HAL_ERROR_BUSY) {
        status.tx_busy++;
    } else {
        counts.tx_errors++;
    }
    return result;
}

bool hal_can_receive(hal_can_frame_t *frame)
{
    if (!started || !host_sampling_rx_open() || !backend->receive(backend_context, frame)) {
        return false;
    }
    counts.received++;
    return true;
}

void hal_can_get_status(hal_can_status_t *out)
{
    *out = status;
}
