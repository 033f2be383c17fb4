/* The settings in persistent storage: one record per storage slot (hal_storage.h), written
 * to the slot that does not hold the newest record, so a save interrupted by a reset leaves
 * the previous settings readable.
 *
 * A record is the payload (app_settings_t as stored bytes) followed by a header written last:
 * magic "APS1" (0x31535041 little-endian), version, payload size, a sequence number and a
 * CRC-32 over the header fields before it and the payload. A torn write leaves the header
 * erased or its CRC wrong; either way the slot does not count. Saves always write the
 * current version; the header sits right after the payload, so its offset is the version's
 * payload size (288 bytes now, 244 in version 1). */
#ifndef ARMPOSE_SETTINGS_STORE_H
#define ARMPOSE_SETTINGS_STORE_H

#include <stdbool.h>
#include <stdint.h>

#include "app_settings.h"
#include "armpose/check_result.h"
#include "hal_status.h"

#define SETTINGS_STORE_MAGIC 0x31535041u
/* Bump with any change of app_settings_t, and teach settings_store.c to read the older
 * layout: a board must keep its patient's settings across a firmware update. Version 2 added
 * the shoulder, the mount and the accelerometer points as positions; version 1 records
 * load with the points on the axis at their stored distances and the shoulder and mount at
 * their defaults. */
#define SETTINGS_STORE_VERSION 2u

typedef enum {
    SETTINGS_SOURCE_FLASH = 0,
    SETTINGS_SOURCE_DEFAULTS_EMPTY,  /* no slot held a record */
    SETTINGS_SOURCE_DEFAULTS_INVALID /* records were there, none passed (CRC, version,
                                       * size or the settings' own validation) */
} settings_source_t;

typedef struct {
    bool holds_record; /* `slot` holds the newest valid record */
    uint32_t slot;
    uint32_t sequence;
    uint32_t rejected_records; /* at the last load: slots with a record that failed */
} settings_store_t;

typedef enum {
    SETTINGS_SAVE_OK = 0,
    SETTINGS_SAVE_INVALID, /* app_settings_validate refused them: nothing written */
    SETTINGS_SAVE_STORAGE  /* erase or write failed; the previous record is kept */
} settings_save_result_t;

/* Reads both slots and fills *settings from the newest valid record, or with the defaults
 * (the return value says which and why). Never fails. */
ARMPOSE_CHECK_RESULT
settings_source_t settings_store_load(settings_store_t *store, app_settings_t *settings);
ARMPOSE_CHECK_RESULT
settings_save_result_t settings_store_save(settings_store_t *store, const app_settings_t *settings);

#endif
