/* fw_text.c - see fw_text.h. */
#include "fw_text.h"

#include "fw_platform.h"

void fw_put_unsigned(uint32_t value)
{
    char digits[11];
    int at = 10;
    digits[at] = '\0';
    do {
        digits[--at] = (char)('0' + value % 10u);
        value /= 10u;
    } while (value != 0);
    fw_write(&digits[at]);
}

void fw_put_signed(int32_t value)
{
    if (value < 0) {
        fw_write("-");
        fw_put_unsigned(0u - (uint32_t)value); /* also right for INT32_MIN */
    } else {
        fw_put_unsigned((uint32_t)value);
    }
}

void fw_put_hex(uint32_t value)
{
    static const char hex[] = "0123456789abcdef";
    char digits[9];
    int i;
    for (i = 7; i >= 0; --i) {
        digits[i] = hex[value & 0xFu];
        value >>= 4;
    }
    digits[8] = '\0';
    fw_write(digits);
}
