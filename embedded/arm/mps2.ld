/*
 * Linker script for the QEMU mps2-an500 (Cortex-M7) and mps2-an386 (Cortex-M4F)
 * boards: one 4 MiB SSRAM at address 0 holds everything. With -kernel QEMU loads
 * the ELF at its load addresses and newlib's _start does not copy .data, so every
 * section is linked where it is loaded (VMA = LMA). Flash/RAM figures are taken
 * per section (text+rodata = flash, data+bss = RAM), not from this layout.
 */
ENTRY(Reset_Handler)

MEMORY
{
    SSRAM1 (rwx) : ORIGIN = 0x00000000, LENGTH = 4M
}

SECTIONS
{
    .vectors : { KEEP(*(.vectors)) } > SSRAM1
    .text : {
        *(.text .text.*)
        KEEP(*(.init)) KEEP(*(.fini))
        *(.glue_7 .glue_7t .vfp11_veneer .v4_bx)
    } > SSRAM1
    .rodata : { *(.rodata .rodata.*) } > SSRAM1
    .ARM.extab : { *(.ARM.extab* .gnu.linkonce.armextab.*) } > SSRAM1
    .ARM.exidx : {
        __exidx_start = .;
        *(.ARM.exidx* .gnu.linkonce.armexidx.*)
        __exidx_end = .;
    } > SSRAM1
    .preinit_array : {
        PROVIDE_HIDDEN(__preinit_array_start = .);
        KEEP(*(.preinit_array))
        PROVIDE_HIDDEN(__preinit_array_end = .);
    } > SSRAM1
    .init_array : {
        PROVIDE_HIDDEN(__init_array_start = .);
        KEEP(*(SORT(.init_array.*))) KEEP(*(.init_array))
        PROVIDE_HIDDEN(__init_array_end = .);
    } > SSRAM1
    .fini_array : {
        PROVIDE_HIDDEN(__fini_array_start = .);
        KEEP(*(SORT(.fini_array.*))) KEEP(*(.fini_array))
        PROVIDE_HIDDEN(__fini_array_end = .);
    } > SSRAM1
    .data : { *(.data .data.*) } > SSRAM1
    .bss (NOLOAD) : {
        . = ALIGN(8);
        __bss_start__ = .;
        *(.bss .bss.* COMMON)
        . = ALIGN(8);
        __bss_end__ = .;
    } > SSRAM1
    . = ALIGN(8);
    end = .;          /* newlib's _sbrk: the heap starts here (the controller never uses it) */
    __end__ = .;
    __stack_top = ORIGIN(SSRAM1) + LENGTH(SSRAM1);
    __stack = __stack_top;
}
