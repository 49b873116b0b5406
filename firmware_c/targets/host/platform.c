/*
 * platform.c - the host build of the test firmware (x86-64 or any hosted C99 system): stdio
 * console, exit(), no instruction counter (see fw_platform.h).
 */
#include <stdio.h>
#include <stdlib.h>

#include "fw_platform.h"

void fw_write(const char *text)
{
    fputs(text, stdout);
}

void fw_exit(int status)
{
    fflush(stdout);
    exit(status);
}

void fw_counter_start(void)
{
}

uint32_t fw_counter(void)
{
    return 0;
}

void fw_calibrate(uint32_t iterations)
{
    (void)iterations;
}
