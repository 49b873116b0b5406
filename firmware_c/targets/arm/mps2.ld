/* QEMU's MPS2 boards (AN385 Cortex-M3, AN386 Cortex-M4, AN500 Cortex-M7): code in SSRAM1 at 0
 * (where the vector table is fetched), data in SSRAM2/3 at 0x20000000 (we use 256 KiB of it). */
MEMORY
{
    FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 256K
}
INCLUDE sections.ld
