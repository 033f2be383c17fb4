#include "settings_store.h"

#include <stddef.h>
#include <string.h>

#include "crc32.h"
#include "hal_storage.h"

/* The stored layout: 61 four-byte fields. A change that keeps compiling but moves a field
 * would load old records wrongly, so the size is pinned next to the version. */
#define SETTINGS_PAYLOAD_BYTES 244u
typedef char settings_payload_pinned[sizeof(app_settings_t) == SETTINGS_PAYLOAD_BYTES ? 1 : -1];

typedef struct {
    uint32_t magic;
    uint32_t version;
    uint32_t payload_size;
    uint32_t sequence;
    uint32_t crc;                     /* over the four fields above, then the payload */
} record_header_t;

#define HEADER_OFFSET SETTINGS_PAYLOAD_BYTES
#define RECORD_BYTES (SETTINGS_PAYLOAD_BYTES + (uint32_t)sizeof(record_header_t))

static uint32_t record_crc(const record_header_t *header, const app_settings_t *payload)
{
    uint32_t crc = crc32_update(CRC32_INITIAL, header, offsetof(record_header_t, crc));
    return crc32_update(crc, payload, sizeof *payload);
}

typedef enum { SLOT_EMPTY, SLOT_INVALID, SLOT_VALID } slot_state_t;

static slot_state_t read_slot(uint32_t slot, app_settings_t *payload, uint32_t *sequence)
{
    record_header_t header;
    if (hal_storage_slot_size() < RECORD_BYTES ||
        hal_storage_read(slot, HEADER_OFFSET, &header, sizeof header) != HAL_OK) {
        return SLOT_INVALID;
    }
    static const record_header_t erased = {0xffffffffu, 0xffffffffu, 0xffffffffu,
                                           0xffffffffu, 0xffffffffu};
    if (memcmp(&header, &erased, sizeof header) == 0) {
        return SLOT_EMPTY;
    }
    if (header.magic != SETTINGS_STORE_MAGIC || header.version != SETTINGS_STORE_VERSION ||
        header.payload_size != SETTINGS_PAYLOAD_BYTES ||
        hal_storage_read(slot, 0u, payload, SETTINGS_PAYLOAD_BYTES) != HAL_OK ||
        record_crc(&header, payload) != header.crc ||
        app_settings_validate(payload) != APP_SETTINGS_OK) {
        return SLOT_INVALID;
    }
    *sequence = header.sequence;
    return SLOT_VALID;
}

/* Sequence numbers wrap: a is newer when it is less than half the range ahead of b. */
static bool newer(uint32_t a, uint32_t b)
{
    return (uint32_t)(a - b) - 1u < 0x7fffffffu;
}

settings_source_t settings_store_load(settings_store_t *store, app_settings_t *settings)
{
    *store = (settings_store_t){0};
    bool any_record = false;
    for (uint32_t slot = 0; slot < HAL_STORAGE_SLOTS; slot++) {
        app_settings_t candidate;
        uint32_t sequence = 0;
        slot_state_t state = read_slot(slot, &candidate, &sequence);
        any_record |= state != SLOT_EMPTY;
        if (state == SLOT_INVALID) {
            store->rejected_records++;
        } else if (state == SLOT_VALID &&
                   (!store->holds_record || newer(sequence, store->sequence))) {
            store->holds_record = true;
            store->slot = slot;
            store->sequence = sequence;
            *settings = candidate;
        }
    }
    if (store->holds_record) {
        return SETTINGS_SOURCE_FLASH;
    }
    app_settings_default(settings);
    return any_record ? SETTINGS_SOURCE_DEFAULTS_INVALID : SETTINGS_SOURCE_DEFAULTS_EMPTY;
}

settings_save_result_t settings_store_save(settings_store_t *store,
                                           const app_settings_t *settings)
{
    if (app_settings_validate(settings) != APP_SETTINGS_OK) {
        return SETTINGS_SAVE_INVALID;
    }
    uint32_t slot = store->holds_record ? (store->slot + 1u) % HAL_STORAGE_SLOTS : 0u;
    record_header_t header = {
        .magic = SETTINGS_STORE_MAGIC,
        .version = SETTINGS_STORE_VERSION,
        .payload_size = SETTINGS_PAYLOAD_BYTES,
        .sequence = store->holds_record ? store->sequence + 1u : 1u,
    };
    header.crc = record_crc(&header, settings);
    if (hal_storage_slot_size() < RECORD_BYTES || hal_storage_erase(slot) != HAL_OK ||
        hal_storage_write(slot, 0u, settings, SETTINGS_PAYLOAD_BYTES) != HAL_OK ||
        hal_storage_write(slot, HEADER_OFFSET, &header, sizeof header) != HAL_OK) {
        return SETTINGS_SAVE_STORAGE;
    }
    store->holds_record = true;
    store->slot = slot;
    store->sequence = header.sequence;
    return SETTINGS_SAVE_OK;
}
