/*
 * crt.c - the C runtime of the cross targets: fw_start (called by the reset code) sets up the
 * data and bss sections from the linker script's symbols and runs main; memset and memcpy,
 * which the compiler may emit for plain loops even in freestanding code.
 *
 * Built with -fno-tree-loop-distribute-patterns, so that GCC does not turn the loops of memset
 * and memcpy into calls of memset and memcpy.
 */
#include <stddef.h>
#include <stdint.h>

#include "fw_platform.h"

extern uint32_t __data_load[], __data_start[], __data_end[], __bss_start[], __bss_end[];

int main(void);
void fw_start(void);
void *memset(void *destination, int value, size_t size);
void *memcpy(void *destination, const void *source, size_t size);

void fw_start(void)
{
    const size_t data_words = (size_t)((uintptr_t)__data_end - (uintptr_t)__data_start) / 4u;
    const size_t bss_words = (size_t)((uintptr_t)__bss_end - (uintptr_t)__bss_start) / 4u;
    size_t i;
    for (i = 0; i < data_words; ++i) {
        __data_start[i] = __data_load[i];
    }
    for (i = 0; i < bss_words; ++i) {
        __bss_start[i] = 0;
    }
    fw_exit(main());
}

void *memset(void *destination, int value, size_t size)
{
    unsigned char *d = destination;
    size_t i;
    for (i = 0; i < size; ++i) {
        d[i] = (unsigned char)value;
    }
    return destination;
}

void *memcpy(void *destination, const void *source, size_t size)
{
    unsigned char *d = destination;
    const unsigned char *s = source;
    size_t i;
    for (i = 0; i < size; ++i) {
        d[i] = s[i];
    }
    return destination;
}
