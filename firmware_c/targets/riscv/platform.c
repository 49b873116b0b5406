/*
 * platform.c - the RV32 target's console, exit and counter on QEMU's virt board (see
 * fw_platform.h).
 *
 * Console: the NS16550A UART at 0x10000000 (transmit holding register at offset 0, line status
 * at offset 5, bit 5 = transmitter empty). Exit: the board's test finisher at 0x100000; writing
 * 0x5555 ends QEMU with status 0, (status << 16) | 0x3333 with that status. Counter: minstret,
 * which QEMU under -icount advances by exactly one per executed instruction.
 */
#include <stdint.h>

#include "fw_platform.h"

#define FW_UART_THR (*(volatile uint8_t *)0x10000000u)
#define FW_UART_LSR (*(volatile uint8_t *)0x10000005u)
#define FW_UART_THR_EMPTY 0x20u
#define FW_FINISHER (*(volatile uint32_t *)0x00100000u)
#define FW_FINISHER_PASS 0x5555u
#define FW_FINISHER_FAIL 0x3333u

uint32_t fw_instret(void); /* start.S */
void fw_fault(void);

static uint32_t fw_counter_origin;

void fw_write(const char *text)
{
    for (; *text != '\0'; ++text) {
        while ((FW_UART_LSR & FW_UART_THR_EMPTY) == 0) {
        }
        FW_UART_THR = (uint8_t)*text;
    }
}

void fw_exit(int status)
{
    for (;;) {
        FW_FINISHER = status == 0 ? FW_FINISHER_PASS : ((uint32_t)status << 16) | FW_FINISHER_FAIL;
    }
}

void fw_fault(void)
{
    fw_write("fault: a trap was taken\n");
    fw_exit(3);
}

void fw_counter_start(void)
{
    fw_counter_origin = fw_instret();
}

uint32_t fw_counter(void)
{
    return fw_instret() - fw_counter_origin;
}
