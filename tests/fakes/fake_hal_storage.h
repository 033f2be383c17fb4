/* hal_storage.h over RAM, with failures to order: the storage half of a board for tests. */
#ifndef ARMPOSE_FAKE_HAL_STORAGE_H
#define ARMPOSE_FAKE_HAL_STORAGE_H

#include <stdint.h>

#include "hal_storage.h"

#define FAKE_STORAGE_SLOT_SIZE 1024u

typedef struct {
    uint8_t bytes[HAL_STORAGE_SLOTS][FAKE_STORAGE_SLOT_SIZE];
    uint32_t erases;
    uint32_t writes;
    /* Failure injection: the n-th erase or write from now fails (1 = the next), 0 = never.
     * A failing write stops after `torn_bytes` bytes, as a reset in the middle would. */
    uint32_t fail_erase_in;
    uint32_t fail_write_in;
    uint32_t torn_bytes;
} fake_storage_t;

extern fake_storage_t fake_storage;

/* Everything erased, counters and injections cleared. */
void fake_storage_reset(void);

#endif
