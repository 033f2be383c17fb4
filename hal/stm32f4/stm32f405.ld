/* STM32F405xG: 1 MiB flash, 128 KiB SRAM (SRAM1 + SRAM2), 64 KiB CCM data RAM.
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
    FLASH (rx)  : ORIGIN = 0x08000000, LENGTH = 1024K
    SRAM  (rwx) : ORIGIN = 0x20000000, LENGTH = 128K
    CCM   (rw)  : ORIGIN = 0x10000000, LENGTH = 64K
}

SECTIONS
{
    .isr_vector :
    {
        KEEP(*(.isr_vector))
    } > FLASH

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
