/* The emulated platform's startup hooks (hal/stm32f4/startup.h): no clock tree (QEMU's RCC
 * is a stub and its timers run at fixed rates), main's return value becomes the emulator's
 * exit status, and a fault is reported on stderr and ends the run with status 3 instead of
 * hanging until the test's timeout. */
#include <stdint.h>

#include "semihosting.h"
#include "startup.h"
#include "stm32f4_regs.h"

#define EMU_EXIT_FAULT 3

void stm32f4_platform_init(void)
{
}

void stm32f4_platform_exit(int status)
{
    sh_exit(status);
}

static void put_hex(const char *name, uint32_t value)
{
    static const char hex[] = "0123456789abcdef";
    char text[20];
    unsigned i;
    sh_puts_stderr(name);
    text[0] = '0';
    text[1] = 'x';
    for (i = 0; i < 8; i++) {
        text[2 + i] = hex[(value >> (28u - 4u * i)) & 0xfu];
    }
    text[10] = '\0';
    sh_puts_stderr(text);
}

void stm32f4_fault(const stm32f4_exception_frame_t *frame, uint32_t exception)
{
    put_hex("armpose-emu: fault: exception ", exception & 0x1ffu);
    put_hex(" pc ", frame->pc);
    put_hex(" lr ", frame->lr);
    put_hex(" cfsr ", STM32F4_SCB->CFSR);
    put_hex(" hfsr ", STM32F4_SCB->HFSR);
    put_hex(" bfar ", STM32F4_SCB->BFAR);
    put_hex(" mmfar ", STM32F4_SCB->MMFAR);
    sh_puts_stderr("\n");
    sh_exit(EMU_EXIT_FAULT);
}
