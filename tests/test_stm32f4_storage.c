/* hal/stm32f4/storage.c against fake registers and a fake configuration flash: sector
 * erase, word programming including unaligned ends, verification, the flash interface's
 * error flags, locking, and the bounds. The fake flash only clears bits when programmed
 * and refuses writes without PG and PSIZE x32 (tests/stm32f4/fake_stm32f4.c). */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <string.h>

#include <cmocka.h>

#include "hal_storage.h"

#define SLOT_SIZE 16384u

static int setup(void **state)
{
    (void)state;
    fake_stm32f4_reset();
    return 0;
}

static const uint8_t *slot_bytes(uint32_t slot)
{
    return (const uint8_t *)fake_regs.config_flash + slot * SLOT_SIZE;
}

static void assert_locked_and_idle(void)
{
    assert_true(fake_regs.flash_if.CR & STM32F4_FLASH_CR_LOCK);
    assert_false(fake_regs.flash_if.CR & (STM32F4_FLASH_CR_PG | STM32F4_FLASH_CR_SER));
    assert_int_equal(fake.flash_bad_writes, 0u);
}

static void test_slot_size(void **state)
{
    (void)state;
    assert_int_equal(hal_storage_slot_size(), SLOT_SIZE);
}

static void test_erase_sector(void **state)
{
    (void)state;
    fake_flash_fill(0x00u);
    fake_regs.flash_if.ACR = 0x705u; /* as hal_board_init leaves it */
    assert_int_equal(hal_storage_erase(1u), HAL_OK);
    assert_int_equal(fake.erases[2], 1u); /* slot 1 = sector 2 */
    assert_int_equal(fake.erases[1], 0u);
    for (uint32_t i = 0; i < SLOT_SIZE; i++) {
        assert_int_equal(slot_bytes(1u)[i], 0xFFu);
        assert_int_equal(slot_bytes(0u)[i], 0x00u);
    }
    assert_locked_and_idle();
    assert_int_equal(hal_storage_erase(0u), HAL_OK);
    assert_int_equal(fake.erases[1], 1u);
    assert_int_equal(slot_bytes(0u)[SLOT_SIZE - 1u], 0xFFu);
    assert_int_equal(fake.erases[0] + fake.erases[3], 0u);
    /* The data cache flushed (DCRST is left clear) and enabled again. */
    assert_int_equal(fake_regs.flash_if.ACR, 0x705u);
}

static void test_write_and_read_back(void **state)
{
    (void)state;
    uint8_t data[64];
    for (uint32_t i = 0; i < sizeof data; i++) {
        data[i] = (uint8_t)(i * 7u + 3u);
    }
    assert_int_equal(hal_storage_write(0u, 128u, data, sizeof data), HAL_OK);
    assert_memory_equal(slot_bytes(0u) + 128u, data, sizeof data);
    assert_int_equal(fake.words_programmed, 16u);
    assert_int_equal(slot_bytes(0u)[127], 0xFFu);
    assert_int_equal(slot_bytes(0u)[192], 0xFFu);
    assert_locked_and_idle();

    uint8_t back[64];
    assert_int_equal(hal_storage_read(0u, 128u, back, sizeof back), HAL_OK);
    assert_memory_equal(back, data, sizeof data);
}

static void test_unaligned_write(void **state)
{
    (void)state;
    const uint8_t first[7] = {1, 2, 3, 4, 5, 6, 7};
    assert_int_equal(hal_storage_write(1u, 5u, first, sizeof first), HAL_OK);
    const uint8_t expected[16] = {0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 1,    2,    3,
                                  4,    5,    6,    7,    0xFF, 0xFF, 0xFF, 0xFF};
    assert_memory_equal(slot_bytes(1u), expected, sizeof expected);
    assert_int_equal(fake.words_programmed, 2u);
    /* The next bytes of a partly written word: the earlier ones stay. */
    const uint8_t second[3] = {0xA0, 0xA1, 0xA2};
    assert_int_equal(hal_storage_write(1u, 12u, second, 1u), HAL_OK);
    assert_int_equal(hal_storage_write(1u, 13u, second + 1, 2u), HAL_OK);
    const uint8_t after[16] = {0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 1,    2,    3,
                               4,    5,    6,    7,    0xA0, 0xA1, 0xA2, 0xFF};
    assert_memory_equal(slot_bytes(1u), after, sizeof after);
    /* Unaligned source data. */
    uint8_t buffer[12] = {0};
    for (uint32_t i = 0; i < sizeof buffer; i++) {
        buffer[i] = (uint8_t)(0x40u + i);
    }
    assert_int_equal(hal_storage_write(1u, 100u, buffer + 1, 10u), HAL_OK);
    assert_memory_equal(slot_bytes(1u) + 100u, buffer + 1, 10u);
    assert_locked_and_idle();
}

static void test_verify_failure(void **state)
{
    (void)state;
    /* One bit of word 3 (bytes 12-15) of slot 0 stuck at 0. */
    fake.flash_stuck_word = 3u;
    fake.flash_stuck_zero_bits = 1u << 9;
    const uint8_t data[8] = {0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF};
    assert_int_equal(hal_storage_write(0u, 8u, data, sizeof data), HAL_ERROR_VERIFY);
    assert_int_equal(slot_bytes(0u)[13], 0xFDu);
    assert_locked_and_idle();
    /* The erase's blank check sees it too. */
    assert_int_equal(hal_storage_erase(0u), HAL_ERROR_VERIFY);
    assert_locked_and_idle();
    /* Elsewhere all is well. */
    assert_int_equal(hal_storage_write(0u, 64u, data, sizeof data), HAL_OK);
}

static void test_write_over_written_fails_verify(void **state)
{
    (void)state;
    const uint8_t zeros[4] = {0x0F, 0x0F, 0x0F, 0x0F};
    const uint8_t ones[4] = {0xF0, 0xF0, 0xF0, 0xF0};
    assert_int_equal(hal_storage_write(0u, 0u, zeros, 4u), HAL_OK);
    assert_int_equal(hal_storage_write(0u, 0u, ones, 4u), HAL_ERROR_VERIFY);
    assert_int_equal(slot_bytes(0u)[0], 0x00u); /* what flash does: old AND new */
    assert_int_equal(hal_storage_erase(0u), HAL_OK);
    assert_int_equal(hal_storage_write(0u, 0u, ones, 4u), HAL_OK);
}

static void test_hardware_errors(void **state)
{
    (void)state;
    const uint8_t data[8] = {1, 2, 3, 4, 5, 6, 7, 8};
    fake.flash_error = STM32F4_FLASH_SR_PGSERR;
    assert_int_equal(hal_storage_write(0u, 0u, data, sizeof data), HAL_ERROR_HARDWARE);
    assert_int_equal(fake.words_programmed, 1u); /* stopped at the first */
    assert_locked_and_idle();
    fake.flash_error = STM32F4_FLASH_SR_WRPERR;
    assert_int_equal(hal_storage_erase(1u), HAL_ERROR_HARDWARE);
    assert_locked_and_idle();
    /* The flags of a failed operation do not fail the next. */
    fake.flash_error = 0u;
    assert_int_equal(hal_storage_erase(0u), HAL_OK);
    assert_int_equal(fake_regs.flash_if.SR & STM32F4_FLASH_SR_ERRORS, 0u);
    assert_int_equal(hal_storage_write(0u, 0u, data, sizeof data), HAL_OK);
}

static void test_bounds(void **state)
{
    (void)state;
    uint8_t data[16] = {0};
    assert_int_equal(hal_storage_write(2u, 0u, data, 1u), HAL_ERROR_ARGUMENT);
    assert_int_equal(hal_storage_erase(2u), HAL_ERROR_ARGUMENT);
    assert_int_equal(hal_storage_read(2u, 0u, data, 1u), HAL_ERROR_ARGUMENT);
    assert_int_equal(hal_storage_write(0u, SLOT_SIZE, data, 1u), HAL_ERROR_ARGUMENT);
    assert_int_equal(hal_storage_write(0u, SLOT_SIZE - 8u, data, 9u), HAL_ERROR_ARGUMENT);
    assert_int_equal(hal_storage_write(0u, 8u, data, 0xFFFFFFFFu), HAL_ERROR_ARGUMENT);
    assert_int_equal(hal_storage_read(1u, SLOT_SIZE + 1u, data, 0u), HAL_ERROR_ARGUMENT);
    assert_int_equal(hal_storage_read(1u, 1u, data, SLOT_SIZE), HAL_ERROR_ARGUMENT);
    assert_int_equal(hal_storage_read(1u, 0u, NULL, 4u), HAL_ERROR_ARGUMENT);
    assert_int_equal(hal_storage_write(1u, 0u, NULL, 4u), HAL_ERROR_ARGUMENT);
    assert_int_equal(fake.words_programmed, 0u);
    assert_true(fake_regs.flash_if.CR & STM32F4_FLASH_CR_LOCK); /* never unlocked */
    /* The last bytes and empty transfers are fine. */
    assert_int_equal(hal_storage_write(1u, SLOT_SIZE - 3u, data, 3u), HAL_OK);
    assert_int_equal(hal_storage_read(1u, SLOT_SIZE, data, 0u), HAL_OK);
    assert_int_equal(hal_storage_write(0u, SLOT_SIZE, data, 0u), HAL_OK);
    /* Slot 1's last bytes are the end of the fake flash: nothing past it was touched. */
    assert_int_equal(slot_bytes(1u)[SLOT_SIZE - 4u], 0xFFu);
    assert_int_equal(slot_bytes(1u)[SLOT_SIZE - 1u], 0x00u);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(test_slot_size, setup),
        cmocka_unit_test_setup(test_erase_sector, setup),
        cmocka_unit_test_setup(test_write_and_read_back, setup),
        cmocka_unit_test_setup(test_unaligned_write, setup),
        cmocka_unit_test_setup(test_verify_failure, setup),
        cmocka_unit_test_setup(test_write_over_written_fails_verify, setup),
        cmocka_unit_test_setup(test_hardware_errors, setup),
        cmocka_unit_test_setup(test_bounds, setup),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
