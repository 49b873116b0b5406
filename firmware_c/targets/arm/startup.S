/*
 * startup.S - Armv6-M / Armv7-M startup for the test firmware (written from the Armv7-M
 * Architecture Reference Manual, B1.5.2-B1.5.3: the vector table holds the initial main stack
 * pointer, then the addresses of the reset handler and of the exception handlers; Thumb
 * addresses have bit 0 set, which the linker does for .thumb_func and C symbols).
 *
 * Also the two routines that must be exact instructions: the semihosting trap (BKPT 0xAB on
 * M-profile, operation in r0, argument in r1, result in r0) and the calibration loop.
 */
    .syntax unified
    .thumb

    .section .vectors, "a"
    .global fw_vectors
fw_vectors:
    .word __stack_top      /* initial SP */
    .word fw_reset         /* Reset */
    .word fw_fault         /* NMI */
    .word fw_fault         /* HardFault */
    .word fw_fault         /* MemManage (v7-M) */
    .word fw_fault         /* BusFault (v7-M) */
    .word fw_fault         /* UsageFault (v7-M) */
    .word 0, 0, 0, 0       /* reserved */
    .word fw_fault         /* SVCall */
    .word fw_fault         /* DebugMonitor (v7-M) */
    .word 0                /* reserved */
    .word fw_fault         /* PendSV */
    .word fw_fault         /* SysTick (never enabled as an interrupt) */

    .text
    .thumb_func
    .global fw_reset
fw_reset:
    ldr r0, =__stack_top   /* the core already loaded SP from the table; a debugger may not */
    mov sp, r0
    bl fw_start            /* does not return */
    b .

    .thumb_func
    .global fw_semihost
fw_semihost:
    bkpt 0xab
    bx lr

    .thumb_func
    .global fw_calibrate
fw_calibrate:
1:  subs r0, r0, #1
    bne 1b
    bx lr
