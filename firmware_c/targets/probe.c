/*
 * probe.c - a program that prints one line and ends with status 7, to show on every target that
 * the exit status reaches whoever runs it (so a failing firmware cannot pass for a good one).
 */
#include "fw_platform.h"

int main(void)
{
    fw_write("gfo-probe " FW_TARGET "\n");
    return 7;
}
