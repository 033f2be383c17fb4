/* Settings in persistent storage: load/save round trip, the two slots, every way a record
 * can fail (CRC, version, torn write, invalid content) and the fallback to defaults. */
#include "test_support.h"

#include <math.h>
#include <string.h>

#include "crc32.h"
#include "fake_hal_storage.h"
#include "settings_store.h"

#define HEADER_OFFSET 288u /* the payload's size: the header follows it */
#define V1_HEADER_OFFSET 244u

static int setup(void **state)
{
    (void)state;
    fake_storage_reset();
    return 0;
}

static app_settings_t patient(float upper_arm_m)
{
    app_settings_t settings;
    app_settings_default(&settings);
    settings.upper_arm_m = upper_arm_m;
    return settings;
}

static void test_crc32_check_value(void **state)
{
    (void)state;
    assert_int_equal(crc32_update(CRC32_INITIAL, "123456789", 9), 0xCBF43926u);
    /* In pieces, the same. */
    assert_int_equal(crc32_update(crc32_update(CRC32_INITIAL, "1234", 4), "56789", 5), 0xCBF43926u);
    assert_int_equal(crc32_update(CRC32_INITIAL, "", 0), 0u);
}

static void test_empty_storage_gives_defaults(void **state)
{
    (void)state;
    settings_store_t store;
    app_settings_t loaded = patient(0.99f);
    assert_int_equal(settings_store_load(&store, &loaded), SETTINGS_SOURCE_DEFAULTS_EMPTY);
    app_settings_t expected;
    app_settings_default(&expected);
    assert_memory_equal(&loaded, &expected, sizeof loaded);
    assert_false(store.holds_record);
    assert_int_equal(store.rejected_records, 0);
}

static void test_round_trip_and_alternating_slots(void **state)
{
    (void)state;
    settings_store_t store;
    app_settings_t loaded;
    assert_int_equal(settings_store_load(&store, &loaded), SETTINGS_SOURCE_DEFAULTS_EMPTY);
    app_settings_t first = patient(0.31f);
    assert_int_equal(settings_store_save(&store, &first), SETTINGS_SAVE_OK);
    assert_int_equal(store.slot, 0);
    assert_int_equal(store.sequence, 1);
    app_settings_t second = patient(0.32f);
    assert_int_equal(settings_store_save(&store, &second), SETTINGS_SAVE_OK);
    assert_int_equal(store.slot, 1);
    app_settings_t third = patient(0.33f);
    assert_int_equal(settings_store_save(&store, &third), SETTINGS_SAVE_OK);
    assert_int_equal(store.slot, 0);
    assert_int_equal(store.sequence, 3);

    settings_store_t reloaded;
    assert_int_equal(settings_store_load(&reloaded, &loaded), SETTINGS_SOURCE_FLASH);
    assert_memory_equal(&loaded, &third, sizeof loaded);
    assert_int_equal(reloaded.slot, 0);
    assert_int_equal(reloaded.sequence, 3);
    assert_int_equal(reloaded.rejected_records, 0);
    /* The record: payload, then magic "APS1", version 2, size, sequence, CRC. */
    uint32_t header[5];
    memcpy(header, &fake_storage.bytes[0][HEADER_OFFSET], sizeof header);
    assert_int_equal(header[0], 0x31535041u);
    assert_int_equal(header[1], 2u);
    assert_int_equal(header[2], 288u);
    assert_int_equal(header[3], 3u);
    uint32_t crc = crc32_update(CRC32_INITIAL, header, 16u);
    crc = crc32_update(crc, fake_storage.bytes[0], 288u);
    assert_int_equal(header[4], crc);
}

static void save_two(app_settings_t *older, app_settings_t *newer)
{
    settings_store_t store;
    app_settings_t loaded;
    assert_int_equal(settings_store_load(&store, &loaded), SETTINGS_SOURCE_DEFAULTS_EMPTY);
    *older = patient(0.31f);
    *newer = patient(0.32f);
    assert_int_equal(settings_store_save(&store, older), SETTINGS_SAVE_OK);
    assert_int_equal(settings_store_save(&store, newer), SETTINGS_SAVE_OK); /* slot 1 */
}

static void test_corrupt_newest_falls_back_to_the_older_record(void **state)
{
    (void)state;
    app_settings_t older, newer, loaded;
    save_two(&older, &newer);
    fake_storage.bytes[1][17] ^= 0x01u; /* one bit of the payload */
    settings_store_t store;
    assert_int_equal(settings_store_load(&store, &loaded), SETTINGS_SOURCE_FLASH);
    assert_memory_equal(&loaded, &older, sizeof loaded);
    assert_int_equal(store.rejected_records, 1);
    /* The next save overwrites the bad slot, not the good one. */
    app_settings_t next = patient(0.34f);
    assert_int_equal(settings_store_save(&store, &next), SETTINGS_SAVE_OK);
    assert_int_equal(store.slot, 1);
    assert_int_equal(settings_store_load(&store, &loaded), SETTINGS_SOURCE_FLASH);
    assert_memory_equal(&loaded, &next, sizeof loaded);
}

static void test_every_slot_bad_gives_defaults(void **state)
{
    (void)state;
    app_settings_t older, newer, loaded;
    save_two(&older, &newer);
    fake_storage.bytes[0][HEADER_OFFSET + 16u] ^= 0x80u; /* a CRC bit */
    fake_storage.bytes[1][HEADER_OFFSET + 4u] = 3u;      /* a version this build lacks */
    settings_store_t store;
    assert_int_equal(settings_store_load(&store, &loaded), SETTINGS_SOURCE_DEFAULTS_INVALID);
    app_settings_t expected;
    app_settings_default(&expected);
    assert_memory_equal(&loaded, &expected, sizeof loaded);
    assert_int_equal(store.rejected_records, 2);
}

/* A record whose CRC is right but whose content is not a valid setting (written by a
 * different build, say) is refused like a corrupt one. */
static void test_valid_crc_invalid_settings_is_refused(void **state)
{
    (void)state;
    settings_store_t store;
    app_settings_t loaded;
    assert_int_equal(settings_store_load(&store, &loaded), SETTINGS_SOURCE_DEFAULTS_EMPTY);
    app_settings_t good = patient(0.31f);
    assert_int_equal(settings_store_save(&store, &good), SETTINGS_SAVE_OK);
    app_settings_t bad = good;
    bad.upper_arm_m = NAN;
    memcpy(fake_storage.bytes[0], &bad, sizeof bad);
    uint32_t header[5];
    memcpy(header, &fake_storage.bytes[0][HEADER_OFFSET], sizeof header);
    uint32_t crc = crc32_update(CRC32_INITIAL, header, 16u);
    header[4] = crc32_update(crc, &bad, sizeof bad);
    memcpy(&fake_storage.bytes[0][HEADER_OFFSET], header, sizeof header);
    assert_int_equal(settings_store_load(&store, &loaded), SETTINGS_SOURCE_DEFAULTS_INVALID);
}

static void test_torn_save_keeps_the_previous_record(void **state)
{
    (void)state;
    settings_store_t store;
    app_settings_t loaded;
    assert_int_equal(settings_store_load(&store, &loaded), SETTINGS_SOURCE_DEFAULTS_EMPTY);
    app_settings_t first = patient(0.31f);
    assert_int_equal(settings_store_save(&store, &first), SETTINGS_SAVE_OK);
    /* The header write of the next save stops after 6 bytes. */
    fake_storage.fail_write_in = 2u;
    fake_storage.torn_bytes = 6u;
    app_settings_t second = patient(0.32f);
    assert_int_equal(settings_store_save(&store, &second), SETTINGS_SAVE_STORAGE);
    assert_int_equal(store.slot, 0);
    assert_int_equal(settings_store_load(&store, &loaded), SETTINGS_SOURCE_FLASH);
    assert_memory_equal(&loaded, &first, sizeof loaded);
    assert_int_equal(store.rejected_records, 1);
    /* And an erase that fails is reported, the record still there. */
    fake_storage.fail_erase_in = 1u;
    assert_int_equal(settings_store_save(&store, &second), SETTINGS_SAVE_STORAGE);
    assert_int_equal(settings_store_load(&store, &loaded), SETTINGS_SOURCE_FLASH);
    assert_memory_equal(&loaded, &first, sizeof loaded);
}

static void test_invalid_settings_are_not_saved(void **state)
{
    (void)state;
    settings_store_t store;
    app_settings_t loaded;
    assert_int_equal(settings_store_load(&store, &loaded), SETTINGS_SOURCE_DEFAULTS_EMPTY);
    app_settings_t bad = patient(-1.0f);
    assert_int_equal(settings_store_save(&store, &bad), SETTINGS_SAVE_INVALID);
    assert_int_equal(fake_storage.erases, 0);
    assert_int_equal(fake_storage.writes, 0);
}

/* Sequence numbers wrap: 0 follows 0xffffffff. */
static void test_sequence_wraps(void **state)
{
    (void)state;
    settings_store_t store = {.holds_record = true, .slot = 1u, .sequence = 0xfffffffeu};
    app_settings_t a = patient(0.31f), b = patient(0.32f), loaded;
    assert_int_equal(settings_store_save(&store, &a), SETTINGS_SAVE_OK); /* slot 0, ...ff */
    assert_int_equal(store.sequence, 0xffffffffu);
    assert_int_equal(settings_store_save(&store, &b), SETTINGS_SAVE_OK); /* slot 1, 0 */
    assert_int_equal(store.sequence, 0u);
    assert_int_equal(settings_store_load(&store, &loaded), SETTINGS_SOURCE_FLASH);
    assert_memory_equal(&loaded, &b, sizeof loaded);
    assert_int_equal(store.slot, 1);
}

/* ---------------------------------------------------------------------------------------
 * Records of version 1, as boards in the field hold them: written here byte by byte in
 * that version's layout (61 words: upper arm, forearm, accel A and B distances, handle
 * offset, the three triads' calibrations, posture rate, status rate, pose stale, pose
 * fault), header after byte 244, erased flash behind it. */

typedef struct {
    uint8_t bytes[V1_HEADER_OFFSET];
    size_t used;
} v1_image_t;

static void put(v1_image_t *image, const void *data, size_t size)
{
    assert_true(image->used + size <= sizeof image->bytes);
    memcpy(&image->bytes[image->used], data, size);
    image->used += size;
}

static void put_float(v1_image_t *image, float value)
{
    put(image, &value, sizeof value);
}

static void put_word(v1_image_t *image, uint32_t value)
{
    put(image, &value, sizeof value);
}

static void write_v1_record(uint32_t slot, uint32_t sequence, float upper_arm_m, float accel_a_m,
                            float accel_b_m, uint32_t posture_rate_hz)
{
    app_settings_t d;
    app_settings_default(&d);
    v1_image_t image = {.used = 0};
    put_float(&image, upper_arm_m);
    put_float(&image, 0.26f);
    put_float(&image, accel_a_m);
    put_float(&image, accel_b_m);
    put(&image, &d.handle_offset, sizeof d.handle_offset);
    put(&image, &d.accel_a, sizeof d.accel_a);
    put(&image, &d.accel_b, sizeof d.accel_b);
    put(&image, &d.gyro, sizeof d.gyro);
    put_word(&image, posture_rate_hz);
    put_word(&image, 10u);
    put_word(&image, 30u);
    put_word(&image, 700u);
    assert_int_equal(image.used, V1_HEADER_OFFSET);
    uint32_t header[5] = {0x31535041u, 1u, V1_HEADER_OFFSET, sequence, 0u};
    uint32_t crc = crc32_update(CRC32_INITIAL, header, 16u);
    header[4] = crc32_update(crc, image.bytes, V1_HEADER_OFFSET);
    memset(fake_storage.bytes[slot], 0xff, sizeof fake_storage.bytes[slot]);
    memcpy(fake_storage.bytes[slot], image.bytes, V1_HEADER_OFFSET);
    memcpy(&fake_storage.bytes[slot][V1_HEADER_OFFSET], header, sizeof header);
}

static void test_version_1_record_keeps_its_values(void **state)
{
    (void)state;
    write_v1_record(0u, 7u, 0.33f, 0.09f, 0.24f, 50u);
    settings_store_t store;
    app_settings_t loaded;
    assert_int_equal(settings_store_load(&store, &loaded), SETTINGS_SOURCE_FLASH);
    assert_true(store.holds_record);
    assert_int_equal(store.slot, 0);
    assert_int_equal(store.sequence, 7);
    assert_int_equal(store.rejected_records, 0);
    assert_true(loaded.upper_arm_m == 0.33f && loaded.forearm_m == 0.26f);
    /* The distances become points on the axis. */
    assert_true(loaded.accel_a_m.x == 0.0f && loaded.accel_a_m.y == 0.0f &&
                loaded.accel_a_m.z == -0.09f);
    assert_true(loaded.accel_b_m.x == 0.0f && loaded.accel_b_m.y == 0.0f &&
                loaded.accel_b_m.z == -0.24f);
    assert_int_equal(loaded.posture_rate_hz, 50);
    assert_int_equal(loaded.pose_stale_ms, 30);
    assert_int_equal(loaded.pose_fault_ms, 700);
    /* The new fields at their defaults. */
    app_settings_t d;
    app_settings_default(&d);
    assert_memory_equal(&loaded.shoulder_m, &d.shoulder_m, sizeof d.shoulder_m);
    assert_memory_equal(&loaded.mount, &d.mount, sizeof d.mount);
    assert_memory_equal(&loaded.gyro, &d.gyro, sizeof d.gyro);
    assert_int_equal(app_settings_validate(&loaded), APP_SETTINGS_OK);
}

/* The next save writes version 2 to the other slot with the next sequence number; the old
 * record stays as the fallback. */
static void test_version_1_record_upgrades_on_save(void **state)
{
    (void)state;
    write_v1_record(0u, 7u, 0.33f, 0.09f, 0.24f, 50u);
    settings_store_t store;
    app_settings_t loaded;
    assert_int_equal(settings_store_load(&store, &loaded), SETTINGS_SOURCE_FLASH);
    app_settings_t migrated = loaded;
    loaded.shoulder_m = (vec3_t){0.01f, -0.3f, 0.05f};
    assert_int_equal(settings_store_save(&store, &loaded), SETTINGS_SAVE_OK);
    assert_int_equal(store.slot, 1);
    assert_int_equal(store.sequence, 8);
    uint32_t header[5];
    memcpy(header, &fake_storage.bytes[1][HEADER_OFFSET], sizeof header);
    assert_int_equal(header[1], 2u);
    app_settings_t reloaded;
    assert_int_equal(settings_store_load(&store, &reloaded), SETTINGS_SOURCE_FLASH);
    assert_memory_equal(&reloaded, &loaded, sizeof loaded);
    assert_int_equal(store.slot, 1);
    /* The version 2 record corrupted: back to the version 1 one, migrated again. */
    fake_storage.bytes[1][40] ^= 0x04u;
    assert_int_equal(settings_store_load(&store, &reloaded), SETTINGS_SOURCE_FLASH);
    assert_memory_equal(&reloaded, &migrated, sizeof migrated);
    assert_int_equal(store.slot, 0);
    assert_int_equal(store.rejected_records, 1);
}

/* A newer version 1 record wins over an older version 2 one: sequence numbers decide. */
static void test_versions_compete_by_sequence(void **state)
{
    (void)state;
    settings_store_t store = {.holds_record = true, .slot = 1u, .sequence = 2u};
    app_settings_t v2 = patient(0.31f), loaded;
    assert_int_equal(settings_store_save(&store, &v2), SETTINGS_SAVE_OK); /* slot 0, 3 */
    write_v1_record(1u, 4u, 0.35f, 0.1f, 0.22f, 100u);
    assert_int_equal(settings_store_load(&store, &loaded), SETTINGS_SOURCE_FLASH);
    assert_int_equal(store.slot, 1);
    assert_true(loaded.upper_arm_m == 0.35f);
    write_v1_record(1u, 2u, 0.35f, 0.1f, 0.22f, 100u);
    assert_int_equal(settings_store_load(&store, &loaded), SETTINGS_SOURCE_FLASH);
    assert_int_equal(store.slot, 0);
    assert_memory_equal(&loaded, &v2, sizeof v2);
}

static void test_bad_version_1_records_are_refused(void **state)
{
    (void)state;
    settings_store_t store;
    app_settings_t loaded;
    /* A CRC that does not match. */
    write_v1_record(0u, 1u, 0.33f, 0.09f, 0.24f, 50u);
    fake_storage.bytes[0][3] ^= 0x10u;
    /* Values the settings refuse (A and B at one point), with a right CRC. */
    write_v1_record(1u, 2u, 0.33f, 0.1f, 0.1f, 50u);
    assert_int_equal(settings_store_load(&store, &loaded), SETTINGS_SOURCE_DEFAULTS_INVALID);
    assert_int_equal(store.rejected_records, 2);
    app_settings_t d;
    app_settings_default(&d);
    assert_memory_equal(&loaded, &d, sizeof d);
    /* A version 1 header claiming the version 2 size, or an unknown version 3. */
    fake_storage_reset();
    write_v1_record(0u, 1u, 0.33f, 0.09f, 0.24f, 50u);
    fake_storage.bytes[0][V1_HEADER_OFFSET + 8u] = (uint8_t)HEADER_OFFSET;
    write_v1_record(1u, 2u, 0.33f, 0.09f, 0.24f, 50u);
    fake_storage.bytes[1][V1_HEADER_OFFSET + 4u] = 3u;
    assert_int_equal(settings_store_load(&store, &loaded), SETTINGS_SOURCE_DEFAULTS_INVALID);
    assert_int_equal(store.rejected_records, 2);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_crc32_check_value),
        cmocka_unit_test_setup(test_empty_storage_gives_defaults, setup),
        cmocka_unit_test_setup(test_round_trip_and_alternating_slots, setup),
        cmocka_unit_test_setup(test_corrupt_newest_falls_back_to_the_older_record, setup),
        cmocka_unit_test_setup(test_every_slot_bad_gives_defaults, setup),
        cmocka_unit_test_setup(test_valid_crc_invalid_settings_is_refused, setup),
        cmocka_unit_test_setup(test_torn_save_keeps_the_previous_record, setup),
        cmocka_unit_test_setup(test_invalid_settings_are_not_saved, setup),
        cmocka_unit_test_setup(test_sequence_wraps, setup),
        cmocka_unit_test_setup(test_version_1_record_keeps_its_values, setup),
        cmocka_unit_test_setup(test_version_1_record_upgrades_on_save, setup),
        cmocka_unit_test_setup(test_versions_compete_by_sequence, setup),
        cmocka_unit_test_setup(test_bad_version_1_records_are_refused, setup),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
