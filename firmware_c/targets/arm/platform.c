/*
 * platform.c - the Arm targets' console, exit and counter (see fw_platform.h).
 *
 * Console and exit use semihosting (Arm "Semihosting for AArch32 and AArch64", version 2):
 * SYS_WRITE0 (0x04) writes a NUL-terminated string; SYS_EXIT_EXTENDED (0x20) takes a block
 * {reason, subcode}, and reason ADP_Stopped_ApplicationExit (0x20026) makes the debugger (QEMU)
 * exit with the subcode as its status.
 *
 * The counter is SysTick (Armv7-M ARM B3.3; also in Armv6-M): a 24-bit down counter at
 * 0xE000E010 (CSR), 0xE000E014 (RVR), 0xE000E018 (CVR), clocked by the processor clock when
 * CSR.CLKSOURCE = 1. Under QEMU's -icount shift=0 each instruction advances virtual time by
 * 1 ns, so the count is a fixed number of instructions per tick (calibrated with fw_calibrate).
 */
#include <stdint.h>

#include "fw_platform.h"

#define FW_SYS_WRITE0 0x04
#define FW_SYS_EXIT_EXTENDED 0x20
#define FW_ADP_STOPPED_APPLICATION_EXIT 0x20026u

#define FW_SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define FW_SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define FW_SYST_CVR (*(volatile uint32_t *)0xE000E018u)
#define FW_SYST_MAX 0x00FFFFFFu

static uint32_t fw_counter_origin;

int fw_semihost(int operation, const void *argument); /* startup.S */
void fw_fault(void);

void fw_write(const char *text)
{
    (void)fw_semihost(FW_SYS_WRITE0, text);
}

void fw_exit(int status)
{
    const uint32_t block[2] = {FW_ADP_STOPPED_APPLICATION_EXIT, (uint32_t)status};
    for (;;) {
        (void)fw_semihost(FW_SYS_EXIT_EXTENDED, block);
    }
}

void fw_fault(void)
{
    fw_write("fault: an exception was taken\n");
    fw_exit(3);
}

void fw_counter_start(void)
{
    FW_SYST_CSR = 0;
    FW_SYST_RVR = FW_SYST_MAX;
    FW_SYST_CVR = 0;    /* any write clears it; it reloads from RVR on the first tick */
    FW_SYST_CSR = 0x5u; /* ENABLE | CLKSOURCE = processor clock, no interrupt */
    while (FW_SYST_CVR == 0) {
    }
    fw_counter_origin = FW_SYST_CVR;
}

uint32_t fw_counter(void)
{
    /* ticks since fw_counter_start, right for up to 2^24 - 1 ticks */
    return (fw_counter_origin - FW_SYST_CVR) & FW_SYST_MAX;
}
