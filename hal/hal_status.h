/* Result of a HAL call that can fail, shared by every HAL interface in this directory. */
#ifndef ARMPOSE_HAL_STATUS_H
#define ARMPOSE_HAL_STATUS_H

typedef enum {
    HAL_OK = 0,
    HAL_ERROR_ARGUMENT, /* out of the interface's range: nothing was done */
    HAL_ERROR_HARDWARE, /* the peripheral did not respond (a ready flag timed out) */
    HAL_ERROR_BUSY,     /* no room now (all CAN mailboxes full, ...): try again later */
    HAL_ERROR_VERIFY    /* written, but reading back gave something else */
} hal_status_t;

#endif
