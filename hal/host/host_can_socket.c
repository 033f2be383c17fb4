/* The SocketCAN backend of hal_can.h: a raw CAN socket bound to one interface, with the
 * application's acceptance filters (CAN_RAW_FILTER, standard data frames only, as bxCAN's
 * filters configured for 11-bit identifiers), every error class (CAN_RAW_ERR_FILTER,
 * mapped onto hal_can_status_t by host_can.c) and the socket's own drops (SO_RXQ_OVFL) as
 * receive overruns. Nothing blocks but host_can_wait: a full transmit queue is
 * HAL_ERROR_BUSY, which the application loop retries. */
#define _DEFAULT_SOURCE

#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <net/if.h>
#include <poll.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/uio.h>
#include <unistd.h>

#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>

#include "host_hal.h"
#include "sim_text.h"

#define RECEIVE_BUFFER_BYTES (8 * 1024 * 1024)

struct host_can_socket {
    int fd;
    char iface[HOST_CAN_IFACE_MAX];
    char iface_text[HOST_CAN_IFACE_TEXT_MAX]; /* escaped, for messages */
    bool tx_error_reported;
    bool rx_error_reported;
    uint32_t socket_drops; /* SO_RXQ_OVFL's running count, as last seen */
};

static host_can_socket_t *socket_error(host_can_socket_t *s, host_socket_result_t code,
                                       host_socket_result_t *result)
{
    *result = code;
    host_can_socket_close(s);
    return NULL;
}

host_can_socket_t *host_can_socket_open(const char *iface, host_socket_result_t *result,
                                        char error[HOST_ERROR_MAX])
{
    if (strlen(iface) == 0 || strlen(iface) >= HOST_CAN_IFACE_MAX) {
        char shown[SIM_TEXT_SHORT];
        (void)snprintf(error, HOST_ERROR_MAX,
                       "CAN interface name '%s' is not 1 to %u "
                       "characters",
                       sim_text_escape_string(shown, sizeof shown, iface), HOST_CAN_IFACE_MAX - 1u);
        *result = HOST_SOCKET_ERROR;
        return NULL;
    }
    host_can_socket_t *s = calloc(1, sizeof *s);
    if (s == NULL) {
        (void)snprintf(error, HOST_ERROR_MAX, "out of memory");
        *result = HOST_SOCKET_ERROR;
        return NULL;
    }
    (void)snprintf(s->iface, sizeof s->iface, "%s", iface);
    (void)sim_text_escape_string(s->iface_text, sizeof s->iface_text, iface);
    s->fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (s->fd < 0) {
        int e = errno;
        if (e == EAFNOSUPPORT || e == EPROTONOSUPPORT || e == ESOCKTNOSUPPORT) {
            (void)snprintf(error, HOST_ERROR_MAX,
                           "SocketCAN (AF_CAN) is not supported by "
                           "this kernel: cannot open a CAN_RAW socket (%s); --can needs a "
                           "kernel with CAN and CAN_RAW (modules can, can-raw)",
                           strerror(e));
            return socket_error(s, HOST_SOCKET_NO_AF_CAN, result);
        }
        (void)snprintf(error, HOST_ERROR_MAX, "cannot open a CAN_RAW socket: %s", strerror(e));
        return socket_error(s, HOST_SOCKET_ERROR, result);
    }
    struct ifreq ifr;
    memset(&ifr, 0, sizeof ifr);
    (void)snprintf(ifr.ifr_name, sizeof ifr.ifr_name, "%s", iface);
    if (ioctl(s->fd, SIOCGIFINDEX, &ifr) != 0) {
        int e = errno;
        if (e == ENODEV) {
            (void)snprintf(error, HOST_ERROR_MAX, "CAN interface '%s' not found", s->iface_text);
            return socket_error(s, HOST_SOCKET_NO_INTERFACE, result);
        }
        (void)snprintf(error, HOST_ERROR_MAX, "CAN interface '%s': %s", s->iface_text, strerror(e));
        return socket_error(s, HOST_SOCKET_ERROR, result);
    }
    int index = ifr.ifr_ifindex;
    struct sockaddr_can address;
    memset(&address, 0, sizeof address);
    address.can_family = AF_CAN;
    address.can_ifindex = index;
    if (bind(s->fd, (struct sockaddr *)&address, sizeof address) != 0) {
        int e = errno;
        if (e == ENODEV) {
            (void)snprintf(error, HOST_ERROR_MAX, "'%s' is not a CAN interface", s->iface_text);
            return socket_error(s, HOST_SOCKET_NOT_CAN, result);
        }
        (void)snprintf(error, HOST_ERROR_MAX, "cannot bind to CAN interface '%s': %s",
                       s->iface_text, strerror(e));
        return socket_error(s, HOST_SOCKET_ERROR, result);
    }
    if (ioctl(s->fd, SIOCGIFFLAGS, &ifr) == 0 && (ifr.ifr_flags & IFF_UP) == 0) {
        (void)snprintf(error, HOST_ERROR_MAX, "CAN interface '%s' is down (ip link set %s up)",
                       s->iface_text, s->iface_text);
        return socket_error(s, HOST_SOCKET_DOWN, result);
    }
    int flags = fcntl(s->fd, F_GETFL);
    if (flags < 0 || fcntl(s->fd, F_SETFL, flags | O_NONBLOCK) != 0) {
        (void)snprintf(error, HOST_ERROR_MAX, "CAN socket: cannot make it non-blocking: %s",
                       strerror(errno));
        return socket_error(s, HOST_SOCKET_ERROR, result);
    }
    /* Optional: without it the socket's drops go uncounted, nothing else changes. */
    int on = 1;
    (void)setsockopt(s->fd, SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof on);
    /* The default buffer holds some 200 frames, 0.1 s of the robot's 2 kHz: a host process
     * can stall longer than that (a loaded machine, a TCG VM) where the board never would,
     * so ask for seconds of it. Past rmem_max only with CAP_NET_ADMIN (FORCE); failing
     * both just leaves the default, and drops are counted. */
    int bytes = RECEIVE_BUFFER_BYTES;
    if (setsockopt(s->fd, SOL_SOCKET, SO_RCVBUFFORCE, &bytes, sizeof bytes) != 0) {
        (void)setsockopt(s->fd, SOL_SOCKET, SO_RCVBUF, &bytes, sizeof bytes);
    }
    *result = HOST_SOCKET_OK;
    return s;
}

void host_can_socket_close(host_can_socket_t *s)
{
    if (s != NULL) {
        if (s->fd >= 0) {
            (void)close(s->fd);
        }
        free(s);
    }
}

static hal_status_t socket_start(void *context, const hal_can_filter_t *filters, uint32_t count)
{
    host_can_socket_t *s = context;
    struct can_filter raw[HAL_CAN_MAX_FILTERS];
    for (uint32_t i = 0; i < count; i++) {
        /* The flags in the mask keep extended and remote frames out, as the board's
         * standard-identifier filters do. */
        raw[i].can_id = filters[i].id;
        raw[i].can_mask = filters[i].mask | CAN_EFF_FLAG | CAN_RTR_FLAG;
    }
    can_err_mask_t errors = CAN_ERR_MASK;
    if (setsockopt(s->fd, SOL_CAN_RAW, CAN_RAW_FILTER, raw, (socklen_t)(count * sizeof raw[0])) !=
            0 ||
        setsockopt(s->fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &errors, sizeof errors) != 0) {
        fprintf(stderr, "armpose-sim: CAN %s: cannot set the receive filters: %s\n", s->iface_text,
                strerror(errno));
        return HAL_ERROR_HARDWARE;
    }
    return HAL_OK;
}

static void count_socket_drops(host_can_socket_t *s, struct msghdr *message)
{
    for (struct cmsghdr *c = CMSG_FIRSTHDR(message); c != NULL; c = CMSG_NXTHDR(message, c)) {
        if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SO_RXQ_OVFL) {
            uint32_t drops;
            memcpy(&drops, CMSG_DATA(c), sizeof drops);
            hal_can_status_t *status = host_can_status();
            if (drops != s->socket_drops) {
                fprintf(stderr,
                        "armpose-sim: CAN %s: %u frames dropped by the socket (its "
                        "receive buffer was full)\n",
                        s->iface_text, (unsigned)(drops - s->socket_drops));
            }
            status->rx_overruns += drops - s->socket_drops;
            s->socket_drops = drops;
        }
    }
}

static bool socket_receive(void *context, hal_can_frame_t *frame)
{
    host_can_socket_t *s = context;
    for (;;) {
        struct can_frame raw;
        struct iovec vector = {.iov_base = &raw, .iov_len = sizeof raw};
        union {
            char bytes[CMSG_SPACE(sizeof(uint32_t))];
            struct cmsghdr align;
        } control;
        struct msghdr message;
        memset(&message, 0, sizeof message);
        message.msg_iov = &vector;
        message.msg_iovlen = 1;
        message.msg_control = control.bytes;
        message.msg_controllen = sizeof control.bytes;
        ssize_t n = recvmsg(s->fd, &message, MSG_DONTWAIT);
        if (n < 0) {
            if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR &&
                !s->rx_error_reported) {
                s->rx_error_reported = true;
                fprintf(stderr, "armpose-sim: CAN %s: receive: %s\n", s->iface_text,
                        strerror(errno));
            }
            return false;
        }
        count_socket_drops(s, &message);
        if ((size_t)n != sizeof raw) {
            continue;
        }
        if (raw.can_id & CAN_ERR_FLAG) {
            host_can_error_frame(raw.can_id & CAN_ERR_MASK, raw.data);
            continue;
        }
        if ((raw.can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG)) != 0u || raw.can_dlc > CAN_MAX_DLEN) {
            host_can_counts()->filtered++;
            continue;
        }
        frame->id = raw.can_id & CAN_SFF_MASK;
        frame->dlc = raw.can_dlc;
        memcpy(frame->data, raw.data, sizeof frame->data);
        return true;
    }
}

static hal_status_t socket_transmit(void *context, const hal_can_frame_t *frame)
{
    host_can_socket_t *s = context;
    struct can_frame raw;
    memset(&raw, 0, sizeof raw);
    raw.can_id = frame->id;
    raw.can_dlc = frame->dlc;
    memcpy(raw.data, frame->data, frame->dlc);
    ssize_t n = send(s->fd, &raw, sizeof raw, MSG_DONTWAIT);
    if (n == (ssize_t)sizeof raw) {
        return HAL_OK;
    }
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == ENOBUFS || errno == EINTR)) {
        return HAL_ERROR_BUSY;
    }
    if (!s->tx_error_reported) {
        s->tx_error_reported = true;
        fprintf(stderr, "armpose-sim: CAN %s: transmit: %s\n", s->iface_text,
                n < 0 ? strerror(errno) : "short write");
    }
    return HAL_ERROR_HARDWARE;
}

static void socket_wait(void *context, uint64_t timeout_us, bool want_tx)
{
    host_can_socket_t *s = context;
    /* A full transmit queue (ENOBUFS) does not show in POLLOUT, which only reports socket
     * buffer room: retry after a millisecond instead. */
    if (want_tx && timeout_us > 1000u) {
        timeout_us = 1000u;
    }
    int timeout_ms = timeout_us == UINT64_MAX        ? -1
                     : timeout_us / 1000u >= INT_MAX ? INT_MAX
                                                     : (int)((timeout_us + 999u) / 1000u);
    struct pollfd p = {.fd = s->fd, .events = POLLIN, .revents = 0};
    /* EINTR (a signal) and every other outcome just return: the loop looks again. */
    (void)poll(&p, 1, timeout_ms);
}

const host_can_backend_t host_can_socket_backend = {
    .start = socket_start,
    .transmit = socket_transmit,
    .receive = socket_receive,
    .input_waiting = NULL,
    .wait = socket_wait,
};
