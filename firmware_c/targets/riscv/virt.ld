/* QEMU's RISC-V virt board with -bios none: execution starts at the ELF entry in DRAM at
 * 0x80000000; everything lives in RAM (we use 1 MiB), so FLASH is an alias of it. */
MEMORY
{
    RAM (rwx) : ORIGIN = 0x80000000, LENGTH = 1M
}
REGION_ALIAS("FLASH", RAM);
INCLUDE sections.ld
