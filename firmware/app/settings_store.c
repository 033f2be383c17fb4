#include "settings_store.h"

#include <stddef.h>
#include <string.h>

#include "crc32.h"
#include "hal_storage.h"

/* The stored layout: 72 four-byte fields. A change that keeps compiling but moves a field
 * would load old records wrongly, so the size is pinned next to the version. */
#define SETTINGS_PAYLOAD_BYTES 288u
typedef char settings_payload_pinned[sizeof(app_settings_t) == SETTINGS_PAYLOAD_BYTES ? 1 : -1];

/* Version 1 (before the calibration's geometry): the accelerometer points as distances down
 * the humeral axis, no shoulder and no mount. Boards in the field hold such records; they
 * load with their values kept and the shoulder and mount at their defaults. */
#define SETTINGS_V1_VERSION 1u
#define SETTINGS_V1_PAYLOAD_BYTES 244u
typedef struct {
    float upper_arm_m;
    float forearm_m;
    float accel_a_m;
    float accel_b_m;
    quat_t handle_offset;
    sensor_accel_calibration_t accel_a;
    sensor_accel_calibration_t accel_b;
    sensor_gyro_calibration_t gyro;
    uint32_t posture_rate_hz;
    uint32_t status_rate_hz;
    uint32_t pose_stale_ms;
    uint32_t pose_fault_ms;
} settings_v1_t;
typedef char settings_v1_pinned[sizeof(settings_v1_t) == SETTINGS_V1_PAYLOAD_BYTES ? 1 : -1];

typedef struct {
    uint32_t magic;
    uint32_t version;
    uint32_t payload_size;
    uint32_t sequence;
    uint32_t crc; /* over the four fields above, then the payload */
} record_header_t;

/* The header follows the payload, so each version's header has its own offset. */
#define HEADER_OFFSET SETTINGS_PAYLOAD_BYTES
#define V1_HEADER_OFFSET SETTINGS_V1_PAYLOAD_BYTES
#define RECORD_BYTES (SETTINGS_PAYLOAD_BYTES + (uint32_t)sizeof(record_header_t))

static uint32_t record_crc(const record_header_t *header, const void *payload, uint32_t size)
{
    uint32_t crc = crc32_update(CRC32_INITIAL, header, offsetof(record_header_t, crc));
    return crc32_update(crc, payload, size);
}

static void upgrade_v1(const settings_v1_t *old, app_settings_t *settings)
{
    app_settings_default(settings);
    settings->upper_arm_m = old->upper_arm_m;
    settings->forearm_m = old->forearm_m;
    settings->accel_a_m = (vec3_t){0.0f, 0.0f, -old->accel_a_m};
    settings->accel_b_m = (vec3_t){0.0f, 0.0f, -old->accel_b_m};
    settings->handle_offset = old->handle_offset;
    settings->accel_a = old->accel_a;
    settings->accel_b = old->accel_b;
    settings->gyro = old->gyro;
    settings->posture_rate_hz = old->posture_rate_hz;
    settings->status_rate_hz = old->status_rate_hz;
    settings->pose_stale_ms = old->pose_stale_ms;
    settings->pose_fault_ms = old->pose_fault_ms;
}

typedef enum {
    SLOT_EMPTY,
    SLOT_INVALID,
    SLOT_VALID
} slot_state_t;

static bool is_erased(const record_header_t *header)
{
    static const record_header_t erased = {0xffffffffu, 0xffffffffu, 0xffffffffu, 0xffffffffu,
                                           0xffffffffu};
    return memcmp(header, &erased, sizeof *header) == 0;
}

static bool header_is(const record_header_t *header, uint32_t version, uint32_t size)
{
    return header->magic == SETTINGS_STORE_MAGIC && header->version == version &&
           header->payload_size == size;
}

/* A slot holds a current record (header after 288 bytes) or a version 1 one (header after
 * 244 bytes, erased flash behind it). Either header position holding payload bytes of the
 * other version fails the magic, size or CRC. */
static slot_state_t read_slot(uint32_t slot, app_settings_t *payload, uint32_t *sequence)
{
    record_header_t header;
    record_header_t v1_header;
    if (hal_storage_slot_size() < RECORD_BYTES ||
        hal_storage_read(slot, HEADER_OFFSET, &header, sizeof header) != HAL_OK ||
        hal_storage_read(slot, V1_HEADER_OFFSET, &v1_header, sizeof v1_header) != HAL_OK) {
        return SLOT_INVALID;
    }
    if (header_is(&header, SETTINGS_STORE_VERSION, SETTINGS_PAYLOAD_BYTES)) {
        if (hal_storage_read(slot, 0u, payload, SETTINGS_PAYLOAD_BYTES) != HAL_OK ||
            record_crc(&header, payload, SETTINGS_PAYLOAD_BYTES) != header.crc) {
            return SLOT_INVALID;
        }
    } else if (is_erased(&header) &&
               header_is(&v1_header, SETTINGS_V1_VERSION, SETTINGS_V1_PAYLOAD_BYTES)) {
        settings_v1_t old;
        if (hal_storage_read(slot, 0u, &old, SETTINGS_V1_PAYLOAD_BYTES) != HAL_OK ||
            record_crc(&v1_header, &old, SETTINGS_V1_PAYLOAD_BYTES) != v1_header.crc) {
            return SLOT_INVALID;
        }
        upgrade_v1(&old, payload);
        header = v1_header;
    } else if (is_erased(&header) && is_erased(&v1_header)) {
        return SLOT_EMPTY;
    } else {
        return SLOT_INVALID;
    }
    if (app_settings_validate(payload) != APP_SETTINGS_OK) {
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

settings_save_result_t settings_store_save(settings_store_t *store, const app_settings_t *settings)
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
    header.crc = record_crc(&header, settings, SETTINGS_PAYLOAD_BYTES);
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
