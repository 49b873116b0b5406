/*
 * start.S - RV32 machine-mode startup for QEMU's virt board with -bios none (written from the
 * RISC-V privileged specification: mtvec holds the trap handler's address, 4-byte aligned in
 * direct mode; minstret counts retired instructions).
 */
    .section .text.start, "ax"
    .global fw_reset
fw_reset:
    la sp, __stack_top
    la t0, fw_trap
    csrw mtvec, t0
    call fw_start          /* does not return */
1:  j 1b

    .text
    .align 2
fw_trap:
    la sp, __stack_top     /* whatever happened, report it from a known stack */
    call fw_fault
1:  j 1b

    .global fw_calibrate
fw_calibrate:
1:  addi a0, a0, -1
    bnez a0, 1b
    ret

    .global fw_instret
fw_instret:
    csrr a0, minstret      /* low 32 bits of the retired-instruction count */
    ret
