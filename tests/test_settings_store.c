/* Settings in persistent storage: load/save round trip, the two slots, every way a record
 * can fail (CRC, version, torn write, invalid content) and the fallback to defaults. */
#include "test_support.h"

#include <math.h>
#include <string.h>

#include "crc32.h"
#include "fake_hal_storage.h"
#include "settings_store.h"

#define HEADER_OFFSET 244u  /* the payload's size: the header follows it */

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
    assert_int_equal(crc32_update(crc32_update(CRC32_INITIAL, "1234", 4), "56789", 5),
                     0xCBF43926u);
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
    settings_store_load(&store, &loaded);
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
    /* The record: payload, then magic "APS1", version 1, size, sequence, CRC. */
    uint32_t header[5];
    memcpy(header, &fake_storage.bytes[0][HEADER_OFFSET], sizeof header);
    assert_int_equal(header[0], 0x31535041u);
    assert_int_equal(header[1], 1u);
    assert_int_equal(header[2], 244u);
    assert_int_equal(header[3], 3u);
    uint32_t crc = crc32_update(CRC32_INITIAL, header, 16u);
    crc = crc32_update(crc, fake_storage.bytes[0], 244u);
    assert_int_equal(header[4], crc);
}

static void save_two(app_settings_t *older, app_settings_t *newer)
{
    settings_store_t store;
    app_settings_t loaded;
    settings_store_load(&store, &loaded);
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
    fake_storage.bytes[1][HEADER_OFFSET + 4u] = 2u;      /* a version this build lacks */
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
    settings_store_load(&store, &loaded);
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
    settings_store_load(&store, &loaded);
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
    settings_store_load(&store, &loaded);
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
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
