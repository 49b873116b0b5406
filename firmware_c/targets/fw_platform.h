/*
 * fw_platform.h - what the test firmware needs from a target: text output, a self-exit with a
 * status, and a counter of executed instructions (or of ticks proportional to them).
 *
 * Implementations: arm/platform.c (semihosting, SysTick), riscv/platform.c (16550 UART, the
 * virt board's test finisher, minstret) and host/platform.c (stdio, a zero counter).
 */
#ifndef GFO_FW_PLATFORM_H
#define GFO_FW_PLATFORM_H

#include <stdint.h>

/* Write a NUL-terminated string to the console. */
void fw_write(const char *text);

/* Stop the machine (or the process) with this exit status; 0 means every check passed. */
void fw_exit(int status);

/* Start the counter (call once); fw_counter() then grows with executed instructions: one count
 * per instruction on RV32 (minstret), one per SysTick tick on Arm (with QEMU's -icount shift=0 a
 * fixed number of instructions per tick, measured by fw_calibrate); always 0 on the host. */
void fw_counter_start(void);
uint32_t fw_counter(void);

/* A loop of exactly 2 instructions per iteration (subtract, branch), for calibrating the counter;
 * iterations >= 1. Written in assembly so its length does not depend on the compiler. */
void fw_calibrate(uint32_t iterations);

#endif /* GFO_FW_PLATFORM_H */
