/* hal_storage.h on the STM32F405: two configuration slots, flash sectors 1 and 2 (16 KiB
 * each at 0x08004000 and 0x08008000, kept free by stm32f405.ld).
 *
 * Reading is a plain read of the mapped flash. Erasing and programming go through the
 * flash interface: unlocked for the operation (KEYR) and locked again after, whatever the
 * outcome; error flags cleared before and checked after every step (HAL_ERROR_HARDWARE);
 * 32-bit parallelism (PSIZE x32, which needs VDD 2.7-3.6 V, the board's 3.3 V). An erase is
 * blank-checked and a write read back (HAL_ERROR_VERIFY).
 *
 * Offsets and sizes need not be multiples of 4. A word only partly inside the write is
 * programmed with its other bytes as the flash holds them: programming can only clear
 * bits, so bytes programmed with their present value stay as they are (the F405's flash has
 * no ECC that would forbid programming a word twice). Bytes written that were not erased
 * end up as the AND of old and new and fail the verification.
 *
 * The core stalls on every flash fetch while the flash is busy, interrupts included:
 * a sector erase takes 0.25-0.5 s (datasheet, x32), a word 16-100 us. */
#include <stddef.h>
#include <string.h>

#include "hal_storage.h"
#include "stm32f4_cpu.h"
#include "stm32f4_regs.h"

#define STORAGE_ASSERT(name, condition) typedef char storage_assert_##name[(condition) ? 1 : -1]
STORAGE_ASSERT(flash_keyr, offsetof(stm32f4_flash_if_t, KEYR) == 0x04);
STORAGE_ASSERT(flash_sr, offsetof(stm32f4_flash_if_t, SR) == 0x0C);
STORAGE_ASSERT(flash_cr, offsetof(stm32f4_flash_if_t, CR) == 0x10);

/* Bounds far beyond the datasheet maxima (2 s for the erase, 100 us for a word) at any
 * rate a poll can run; they only end a wait on a flash interface that stopped responding. */
#define ERASE_POLLS 400000000u
#define PROGRAM_POLLS 100000u
#define UNLOCK_POLLS 100u

static uintptr_t slot_address(uint32_t slot)
{
    return (uintptr_t)STM32F4_CONFIG_BASE + (uintptr_t)slot * STM32F4_CONFIG_SLOT_SIZE;
}

static bool in_bounds(uint32_t slot, uint32_t offset, uint32_t size)
{
    return slot < HAL_STORAGE_SLOTS && offset <= STM32F4_CONFIG_SLOT_SIZE &&
           size <= STM32F4_CONFIG_SLOT_SIZE - offset;
}

static bool unlock(void)
{
    stm32f4_flash_if_t *flash = STM32F4_FLASH_IF;
    if ((flash->CR & STM32F4_FLASH_CR_LOCK) != 0u) {
        flash->KEYR = STM32F4_FLASH_KEY1;
        flash->KEYR = STM32F4_FLASH_KEY2;
    }
    return stm32f4_wait_bits(&flash->CR, STM32F4_FLASH_CR_LOCK, 0u, UNLOCK_POLLS);
}

static void lock(void)
{
    STM32F4_FLASH_IF->CR = STM32F4_FLASH_CR_LOCK;
}

/* Waits for the end of an operation; false on a timeout or an error flag. */
static bool finish(uint32_t polls)
{
    stm32f4_flash_if_t *flash = STM32F4_FLASH_IF;
    if (!stm32f4_wait_bits(&flash->SR, STM32F4_FLASH_SR_BSY, 0u, polls)) {
        return false;
    }
    return (flash->SR & STM32F4_FLASH_SR_ERRORS) == 0u;
}

/* The data cache may still hold words of the sector as they were; it can only be reset
 * while disabled (RM0090 3.5.2). */
static void flush_data_cache(void)
{
    stm32f4_flash_if_t *flash = STM32F4_FLASH_IF;
    uint32_t acr = flash->ACR;
    flash->ACR = acr & ~STM32F4_FLASH_ACR_DCEN;
    flash->ACR = (acr & ~STM32F4_FLASH_ACR_DCEN) | STM32F4_FLASH_ACR_DCRST;
    flash->ACR = acr & ~STM32F4_FLASH_ACR_DCRST;
}

/* Clears what an earlier operation left: the error flags are write-1-to-clear. */
static bool begin(void)
{
    stm32f4_flash_if_t *flash = STM32F4_FLASH_IF;
    if (!stm32f4_wait_bits(&flash->SR, STM32F4_FLASH_SR_BSY, 0u, PROGRAM_POLLS)) {
        return false;
    }
    flash->SR = STM32F4_FLASH_SR_ERRORS | STM32F4_FLASH_SR_EOP;
    return unlock();
}

uint32_t hal_storage_slot_size(void)
{
    return STM32F4_CONFIG_SLOT_SIZE;
}

hal_status_t hal_storage_read(uint32_t slot, uint32_t offset, void *data, uint32_t size)
{
    if (!in_bounds(slot, offset, size) || (data == NULL && size != 0u)) {
        return HAL_ERROR_ARGUMENT;
    }
    if (size != 0u) {
        memcpy(data, (const void *)(slot_address(slot) + offset), size);
    }
    return HAL_OK;
}

hal_status_t hal_storage_erase(uint32_t slot)
{
    if (slot >= HAL_STORAGE_SLOTS) {
        return HAL_ERROR_ARGUMENT;
    }
    stm32f4_flash_if_t *flash = STM32F4_FLASH_IF;
    if (!begin()) {
        lock();
        return HAL_ERROR_HARDWARE;
    }
    flash->CR = STM32F4_FLASH_CR_PSIZE_X32 | STM32F4_FLASH_CR_SER |
                ((STM32F4_CONFIG_FIRST_SECTOR + slot) << STM32F4_FLASH_CR_SNB_SHIFT);
    flash->CR |= STM32F4_FLASH_CR_STRT;
    bool done = finish(ERASE_POLLS);
    flash->CR &= ~(STM32F4_FLASH_CR_SER | STM32F4_FLASH_CR_SNB_MASK);
    lock();
    flush_data_cache();
    if (!done) {
        return HAL_ERROR_HARDWARE;
    }
    const volatile uint32_t *word = (const volatile uint32_t *)slot_address(slot);
    for (uint32_t i = 0; i < STM32F4_CONFIG_SLOT_SIZE / 4u; i++) {
        if (word[i] != 0xFFFFFFFFu) {
            return HAL_ERROR_VERIFY;
        }
    }
    return HAL_OK;
}

hal_status_t hal_storage_write(uint32_t slot, uint32_t offset, const void *data, uint32_t size)
{
    if (!in_bounds(slot, offset, size) || (data == NULL && size != 0u)) {
        return HAL_ERROR_ARGUMENT;
    }
    if (size == 0u) {
        return HAL_OK;
    }
    const uint8_t *bytes = data;
    uintptr_t base = slot_address(slot);
    stm32f4_flash_if_t *flash = STM32F4_FLASH_IF;
    if (!begin()) {
        lock();
        return HAL_ERROR_HARDWARE;
    }
    flash->CR = STM32F4_FLASH_CR_PSIZE_X32 | STM32F4_FLASH_CR_PG;
    bool done = true;
    uint32_t end = offset + size;
    for (uint32_t at = offset & ~3u; at < end && done; at += 4u) {
        volatile uint32_t *target = (volatile uint32_t *)(base + at);
        uint8_t word[4];
        uint32_t value = *target;
        memcpy(word, &value, sizeof word);
        for (uint32_t i = 0; i < 4u; i++) {
            if (at + i >= offset && at + i < end) {
                word[i] = bytes[at + i - offset];
            }
        }
        memcpy(&value, word, sizeof value);
        *target = value;
        done = finish(PROGRAM_POLLS);
    }
    flash->CR &= ~STM32F4_FLASH_CR_PG;
    lock();
    flush_data_cache();
    if (!done) {
        return HAL_ERROR_HARDWARE;
    }
    const volatile uint8_t *stored = (const volatile uint8_t *)(base + offset);
    for (uint32_t i = 0; i < size; i++) {
        if (stored[i] != bytes[i]) {
            return HAL_ERROR_VERIFY;
        }
    }
    return HAL_OK;
}
