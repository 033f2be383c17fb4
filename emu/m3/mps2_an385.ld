/* QEMU's mps2-an385 (ARM MPS2 with the AN385 Cortex-M3 image): 4 MiB SSRAM1 at 0 holds the
 * vector table and code (QEMU loads the ELF there and the core fetches its reset vector from
 * address 0), 4 MiB SSRAM2/3 at 0x20000000 the data. Only the emulated benchmark images use
 * it; the sections and symbols are hal/stm32f4/stm32f405.ld's, which startup.c and
 * stack_paint.c rely on. */

ENTRY(stm32f4_reset_handler)

__stack_size = DEFINED(__stack_size) ? __stack_size : 8K;

MEMORY
{
    CODE (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
    SRAM (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}

SECTIONS
{
    .isr_vector :
    {
        KEEP(*(.isr_vector))
    } > CODE

    .text :
    {
        *(.text .text.*)
        *(.rodata .rodata.*)
        . = ALIGN(4);
    } > CODE

    .init_array :
    {
        KEEP(*(SORT(.init_array.*)))
        KEEP(*(.init_array))
    } > CODE
    .fini_array :
    {
        KEEP(*(SORT(.fini_array.*)))
        KEEP(*(.fini_array))
    } > CODE

    .ARM.extab :
    {
        *(.ARM.extab* .gnu.linkonce.armextab.*)
    } > CODE
    .ARM.exidx :
    {
        __exidx_start = .;
        *(.ARM.exidx* .gnu.linkonce.armexidx.*)
        __exidx_end = .;
    } > CODE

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
    } > SRAM AT > CODE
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
}
