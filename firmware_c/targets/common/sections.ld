/* The sections of every cross target (included after a MEMORY with FLASH and RAM regions):
 * code and constants in FLASH, initialised data copied from FLASH to RAM by fw_start, zeroed
 * bss, and the stack at the top of RAM, growing down. */
ENTRY(fw_reset)
SECTIONS
{
    .text : {
        KEEP(*(.vectors))
        KEEP(*(.text.start))
        *(.text .text.*)
        *(.rodata .rodata.* .srodata .srodata.*)
        . = ALIGN(4);
    } > FLASH
    .ARM.exidx : { *(.ARM.exidx*) } > FLASH
    .data : {
        __data_start = .;
        *(.data .data.* .sdata .sdata.*)
        . = ALIGN(4);
        __data_end = .;
    } > RAM AT > FLASH
    __data_load = LOADADDR(.data);
    .bss (NOLOAD) : {
        __bss_start = .;
        *(.bss .bss.* .sbss .sbss.* COMMON)
        . = ALIGN(4);
        __bss_end = .;
    } > RAM
    __stack_top = ORIGIN(RAM) + LENGTH(RAM);
}
