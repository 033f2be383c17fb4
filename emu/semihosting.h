/* ARM semihosting (the "Semihosting for AArch32 and AArch64" specification, v2), for the
 * emulated target: `bkpt 0xAB` with the operation in r0 and a parameter block in r1. QEMU
 * serves it with `-semihosting-config enable=on,target=native`; on a real board without a
 * debugger attached the breakpoint would fault, so only the emulated build links this. */
#ifndef ARMPOSE_SEMIHOSTING_H
#define ARMPOSE_SEMIHOSTING_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

/* SYS_OPEN modes (the fopen strings "r" "rb" "r+" "r+b" "w" "wb" ... in order). */
enum {
    SH_MODE_READ_BINARY = 1,
    SH_MODE_WRITE_BINARY = 5,
    SH_MODE_APPEND = 8
};

/* A host file handle, or -1. */
int32_t sh_open(const char *path, uint32_t mode);
bool sh_close(int32_t handle);
/* Bytes read (0 at end of file), or -1 on error. */
int32_t sh_read(int32_t handle, void *buffer, uint32_t size);
/* true when all of it was written. */
bool sh_write(int32_t handle, const void *buffer, uint32_t size);
bool sh_remove(const char *path);
bool sh_rename(const char *from, const char *to);
/* The host's errno of the last failed call. */
int32_t sh_errno(void);
/* The command line QEMU was given (-semihosting-config arg=...), NUL-terminated, or false
 * if it does not fit. */
bool sh_get_cmdline(char *buffer, uint32_t size);
/* Ends the emulation with this exit status (SYS_EXIT_EXTENDED). */
__attribute__((noreturn)) void sh_exit(int status);

/* The console: ":tt" opened for write is the emulator's stdout, for append its stderr.
 * Writes a NUL-terminated string; opens the handle on first use. */
void sh_puts_stdout(const char *text);
void sh_puts_stderr(const char *text);

#endif
