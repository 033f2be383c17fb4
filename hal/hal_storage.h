/* Persistent storage for the configuration: HAL_STORAGE_SLOTS independent slots (flash
 * sectors on the board), each erased as a whole and then written once. Two slots let a new
 * configuration be written while the previous one stays intact until the write is verified.
 *
 * Erased bytes read 0xff. Offsets and sizes are in bytes; writes must stay inside the slot
 * and go to erased bytes. Erasing blocks for up to a few hundred milliseconds on the board
 * (the flash cannot be read meanwhile): call it only outside tracking. */
#ifndef ARMPOSE_HAL_STORAGE_H
#define ARMPOSE_HAL_STORAGE_H

#include <stdint.h>

#include "armpose/check_result.h"
#include "hal_status.h"

#define HAL_STORAGE_SLOTS 2u

uint32_t hal_storage_slot_size(void);
ARMPOSE_CHECK_RESULT
hal_status_t hal_storage_read(uint32_t slot, uint32_t offset, void *data, uint32_t size);
ARMPOSE_CHECK_RESULT
hal_status_t hal_storage_erase(uint32_t slot);
/* Programs and reads back: HAL_ERROR_VERIFY if the flash does not hold what was written. */
ARMPOSE_CHECK_RESULT
hal_status_t hal_storage_write(uint32_t slot, uint32_t offset, const void *data, uint32_t size);

#endif
