/* ARM semihosting calls: see semihosting.h. */
#include "semihosting.h"

#include <string.h>

enum {
    SYS_OPEN = 0x01,
    SYS_CLOSE = 0x02,
    SYS_WRITE = 0x05,
    SYS_READ = 0x06,
    SYS_REMOVE = 0x0E,
    SYS_RENAME = 0x0F,
    SYS_ERRNO = 0x13,
    SYS_GET_CMDLINE = 0x15,
    SYS_EXIT = 0x18,
    SYS_EXIT_EXTENDED = 0x20
};

#define ADP_STOPPED_APPLICATION_EXIT 0x20026u

static uint32_t semihost(uint32_t operation, const volatile void *block)
{
    register uint32_t r0 __asm__("r0") = operation;
    register const volatile void *r1 __asm__("r1") = block;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

int32_t sh_open(const char *path, uint32_t mode)
{
    uint32_t block[3] = {(uint32_t)(uintptr_t)path, mode, (uint32_t)strlen(path)};
    return (int32_t)semihost(SYS_OPEN, block);
}

bool sh_close(int32_t handle)
{
    uint32_t block[1] = {(uint32_t)handle};
    return semihost(SYS_CLOSE, block) == 0u;
}

int32_t sh_read(int32_t handle, void *buffer, uint32_t size)
{
    uint32_t block[3] = {(uint32_t)handle, (uint32_t)(uintptr_t)buffer, size};
    /* Returns the number of bytes NOT read: size at end of file. */
    uint32_t left = semihost(SYS_READ, block);
    if (left > size) {
        return -1;
    }
    return (int32_t)(size - left);
}

bool sh_write(int32_t handle, const void *buffer, uint32_t size)
{
    const uint8_t *p = buffer;
    while (size > 0) {
        uint32_t block[3] = {(uint32_t)handle, (uint32_t)(uintptr_t)p, size};
        /* Returns the number of bytes NOT written. */
        uint32_t left = semihost(SYS_WRITE, block);
        if (left >= size) {
            return false;
        }
        p += size - left;
        size = left;
    }
    return true;
}

bool sh_remove(const char *path)
{
    uint32_t block[2] = {(uint32_t)(uintptr_t)path, (uint32_t)strlen(path)};
    return semihost(SYS_REMOVE, block) == 0u;
}

bool sh_rename(const char *from, const char *to)
{
    uint32_t block[4] = {(uint32_t)(uintptr_t)from, (uint32_t)strlen(from), (uint32_t)(uintptr_t)to,
                         (uint32_t)strlen(to)};
    return semihost(SYS_RENAME, block) == 0u;
}

int32_t sh_errno(void)
{
    return (int32_t)semihost(SYS_ERRNO, NULL);
}

bool sh_get_cmdline(char *buffer, uint32_t size)
{
    volatile uint32_t block[2] = {(uint32_t)(uintptr_t)buffer, size};
    if (size == 0 || semihost(SYS_GET_CMDLINE, block) != 0u) {
        return false;
    }
    uint32_t length = block[1];
    if (length >= size) {
        return false;
    }
    buffer[length] = '\0';
    return true;
}

void sh_exit(int status)
{
    uint32_t block[2] = {ADP_STOPPED_APPLICATION_EXIT, (uint32_t)status};
    (void)semihost(SYS_EXIT_EXTENDED, block);
    /* A host without the extension: the plain call can only say success or failure. */
    (void)semihost(
        SYS_EXIT, (const void *)(uintptr_t)(status == 0 ? ADP_STOPPED_APPLICATION_EXIT : 0x20023u));
    for (;;) {
    }
}

static void console_write(int32_t *handle, uint32_t mode, const char *text)
{
    if (*handle < 0) {
        *handle = sh_open(":tt", mode);
    }
    if (*handle >= 0) {
        (void)sh_write(*handle, text, (uint32_t)strlen(text));
    }
}

static int32_t stdout_handle = -1;
static int32_t stderr_handle = -1;

void sh_puts_stdout(const char *text)
{
    console_write(&stdout_handle, 4u, text);
}

void sh_puts_stderr(const char *text)
{
    console_write(&stderr_handle, SH_MODE_APPEND, text);
}
