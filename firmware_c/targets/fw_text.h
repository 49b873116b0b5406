/*
 * fw_text.h - number output for the test firmware, without printf (the cross targets have no C
 * library): decimal and 8-digit hexadecimal, written through fw_write.
 */
#ifndef GFO_FW_TEXT_H
#define GFO_FW_TEXT_H

#include <stdint.h>

void fw_put_unsigned(uint32_t value);
void fw_put_signed(int32_t value);
void fw_put_hex(uint32_t value); /* exactly 8 lower-case digits */

#endif /* GFO_FW_TEXT_H */
