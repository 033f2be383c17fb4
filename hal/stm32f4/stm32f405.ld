/* STM32F405xG: 1 MiB flash, 128 KiB SRAM (SRAM1 + SRAM2), 64 KiB CCM data RAM.
 *
 * Flash layout: sector 0 (16 KiB) holds only the vector table, which must sit at
 * 0x08000000; sectors 1-2 (2 x 16 KiB) are the configuration slots (hal/stm32f4/storage.c
 * erases and programs them at run time, so nothing of the image may live there); code and
 * constants start at sector 3. Neither the ELF nor the .bin gives the configuration
 * sectors any content. The slot addresses are exported below for tools; storage.c uses
 * the same constants (stm32f4_regs.h), asserted equal here.
 *
 * SRAM layout, bottom up: the stack (grows down towards 0x20000000, so an overflow runs
 * into unmapped memory and faults instead of overwriting data), then .data and .bss. The
 * stack is painted at reset (stack_paint.c) and its high-water mark read at exit.
 *
 * CCM is described for the board build (.ccm, NOLOAD, not DMA-accessible, not zeroed at
 * reset). QEMU 7.2's netduinoplus2 does not model CCM at all: nothing in the emulated image
 * may be placed there.
 *
 * Stack size: 8 KiB unless the link defines __stack_size (-Wl,--defsym=__stack_size=N). */

ENTRY(stm32f4_reset_handler)

__stack_size = DEFINED(__stack_size) ? __stack_size : 8K;

MEMORY
{
    FLASH_VECTORS (rx) : ORIGIN = 0x08000000, LENGTH = 16K     /* sector 0 */
    CONFIG (r)         : ORIGIN = 0x08004000, LENGTH = 32K     /* sectors 1-2 */
    FLASH (rx)         : ORIGIN = 0x0800C000, LENGTH = 1024K - 48K
    SRAM  (rwx)        : ORIGIN = 0x20000000, LENGTH = 128K
    CCM   (rw)         : ORIGIN = 0x10000000, LENGTH = 64K
}

__config_slot_size = 16K;
__config_slot0_start = ORIGIN(CONFIG);
__config_slot1_start = ORIGIN(CONFIG) + __config_slot_size;
__config_end = ORIGIN(CONFIG) + LENGTH(CONFIG);
ASSERT(__config_slot0_start == 0x08004000 && __config_slot_size == 0x4000,
       "stm32f405.ld: CONFIG must be sectors 1-2, as STM32F4_CONFIG_BASE says")

SECTIONS
{
    .isr_vector :
    {
        KEEP(*(.isr_vector))
    } > FLASH_VECTORS

    .text :
    {
        *(.text .text.*)
        *(.rodata .rodata.*)
        . = ALIGN(4);
    } > FLASH

    /* Constructor tables: C needs none and the reset handler runs none; kept so an object
     * that brings one does not become an orphan section. */
    .init_array :
    {
        KEEP(*(SORT(.init_array.*)))
        KEEP(*(.init_array))
    } > FLASH
    .fini_array :
    {
        KEEP(*(SORT(.fini_array.*)))
        KEEP(*(.fini_array))
    } > FLASH

    .ARM.extab :
    {
        *(.ARM.extab* .gnu.linkonce.armextab.*)
    } > FLASH
    .ARM.exidx :
    {
        __exidx_start = .;
        *(.ARM.exidx* .gnu.linkonce.armexidx.*)
        __exidx_end = .;
    } > FLASH

    .stack (NOLOAD) :
    {
        . = ALIGN(8);
        __stack_start = .;
        . = . + __stack_size;
        . = ALIGN(8);
        __stack_end = .;
    } > SRAM

    .data :
    {
        . = ALIGN(4);
        _sdata = .;
        *(.data .data.*)
        . = ALIGN(4);
        _edata = .;
    } > SRAM AT > FLASH
    _sidata = LOADADDR(.data);

    .bss (NOLOAD) :
    {
        . = ALIGN(4);
        _sbss = .;
        *(.bss .bss.*)
        *(COMMON)
        . = ALIGN(4);
        _ebss = .;
    } > SRAM

    .ccm (NOLOAD) :
    {
        *(.ccm .ccm.*)
    } > CCM

    /* No heap: nothing on the target allocates. A library function that would (malloc via
     * _sbrk) fails the link for want of `end`, which is the point. */
}
