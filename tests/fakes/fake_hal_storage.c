#include "fake_hal_storage.h"

#include <string.h>

fake_storage_t fake_storage;

void fake_storage_reset(void)
{
    memset(&fake_storage, 0, sizeof fake_storage);
    memset(fake_storage.bytes, 0xff, sizeof fake_storage.bytes);
}

static int in_slot(uint32_t slot, uint32_t offset, uint32_t size)
{
    return slot < HAL_STORAGE_SLOTS && offset <= FAKE_STORAGE_SLOT_SIZE &&
           size <= FAKE_STORAGE_SLOT_SIZE - offset;
}

static int injected(uint32_t *countdown)
{
    return *countdown != 0u && --*countdown == 0u;
}

uint32_t hal_storage_slot_size(void)
{
    return FAKE_STORAGE_SLOT_SIZE;
}

hal_status_t hal_storage_read(uint32_t slot, uint32_t offset, void *data, uint32_t size)
{
    if (!in_slot(slot, offset, size)) {
        return HAL_ERROR_ARGUMENT;
    }
    memcpy(data, &fake_storage.bytes[slot][offset], size);
    return HAL_OK;
}

hal_status_t hal_storage_erase(uint32_t slot)
{
    if (slot >= HAL_STORAGE_SLOTS) {
        return HAL_ERROR_ARGUMENT;
    }
    fake_storage.erases++;
    if (injected(&fake_storage.fail_erase_in)) {
        return HAL_ERROR_HARDWARE;
    }
    memset(fake_storage.bytes[slot], 0xff, FAKE_STORAGE_SLOT_SIZE);
    return HAL_OK;
}

/* Flash programming can only clear bits: AND, as the real part does. */
hal_status_t hal_storage_write(uint32_t slot, uint32_t offset, const void *data, uint32_t size)
{
    if (!in_slot(slot, offset, size)) {
        return HAL_ERROR_ARGUMENT;
    }
    fake_storage.writes++;
    uint32_t length = size;
    int fail = injected(&fake_storage.fail_write_in);
    if (fail && fake_storage.torn_bytes < size) {
        length = fake_storage.torn_bytes;
    }
    const uint8_t *source = data;
    for (uint32_t i = 0; i < length; i++) {
        fake_storage.bytes[slot][offset + i] &= source[i];
    }
    if (fail) {
        return HAL_ERROR_HARDWARE;
    }
    return memcmp(&fake_storage.bytes[slot][offset], data, size) == 0 ? HAL_OK : HAL_ERROR_VERIFY;
}
