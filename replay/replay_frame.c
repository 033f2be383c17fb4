/* Session rows as ADC frames: see replay_frame.h. */
#include "replay_frame.h"

#include <float.h>
#include <string.h>

typedef char replay_frame_needs_binary64
    [(FLT_RADIX == 2 && DBL_MANT_DIG == 53 && sizeof(double) == sizeof(uint64_t)) ? 1 : -1];

#define FRACTION_BITS 52
#define FRACTION_MASK ((UINT64_C(1) << FRACTION_BITS) - 1u)
#define EXPONENT_MASK 0x7ffu
/* A normal double is m * 2^(biased exponent - EXPONENT_OFFSET) with a 53-bit integer m. */
#define EXPONENT_OFFSET 1075
/* 10^6 = 15625 * 2^6: the power of two goes into the shift, so the product m * 15625 stays
 * below 2^67 and two 64-bit words hold it. */
#define MICRO_ODD 15625u
#define MICRO_TWOS 6

bool replay_frame_time_us(double t_s, uint64_t *time_us)
{
    uint64_t bits;
    memcpy(&bits, &t_s, sizeof bits);
    unsigned biased = (unsigned)(bits >> FRACTION_BITS) & EXPONENT_MASK;
    uint64_t m = bits & FRACTION_MASK;
    bool negative = (bits >> 63) != 0u;

    if (biased == EXPONENT_MASK) {
        return false;
    }
    if (biased == 0u && m == 0u) {
        *time_us = 0u; /* +0 and -0 */
        return true;
    }
    if (negative) {
        return false;
    }
    int exponent;
    if (biased == 0u) {
        exponent = 1 - EXPONENT_OFFSET;
    } else {
        m |= UINT64_C(1) << FRACTION_BITS;
        exponent = (int)biased - EXPONENT_OFFSET;
    }
    /* t * 10^6 = (m * 15625) * 2^shift_left; in range only if that is a right shift of at
     * least 13 (m * 15625 >= 2^65.9 for a normal m), so a non-negative one never is. */
    int shift_left = exponent + MICRO_TWOS;
    if (shift_left >= 0) {
        return false;
    }
    unsigned shift = (unsigned)-shift_left;

    uint64_t high_part = (m >> 32) * MICRO_ODD;        /* < 2^35 */
    uint64_t low_part = (m & 0xffffffffu) * MICRO_ODD; /* < 2^46 */
    uint64_t lo = (high_part << 32) + low_part;
    uint64_t hi = (high_part >> 32) + (lo < low_part ? 1u : 0u);
    if (shift > 67u) {
        *time_us = 0u; /* below half a microsecond */
        return true;
    }
    /* The bit just below the point decides the rounding: halves go up. */
    uint64_t quotient;
    unsigned half_bit;
    if (shift >= 64u) {
        quotient = hi >> (shift - 64u);
        half_bit = (unsigned)(shift == 64u ? lo >> 63 : hi >> (shift - 65u)) & 1u;
    } else {
        if ((hi >> shift) != 0u) {
            return false; /* the quotient needs more than 64 bits */
        }
        quotient = (lo >> shift) | (hi << (64u - shift)); /* 1 <= shift <= 63 */
        half_bit = (unsigned)(lo >> (shift - 1u)) & 1u;
    }
    quotient += half_bit;
    if (quotient >= REPLAY_FRAME_TIME_LIMIT_US) {
        return false;
    }
    *time_us = quotient;
    return true;
}

bool replay_frame_count(const char *text, size_t length, uint32_t *count)
{
    uint64_t value = 0;
    if (length == 0) {
        return false;
    }
    for (size_t i = 0; i < length; i++) {
        if (text[i] < '0' || text[i] > '9') {
            return false;
        }
        value = value * 10u + (uint64_t)(text[i] - '0');
        if (value > UINT32_MAX) {
            return false; /* also stops the accumulation long before it wraps */
        }
    }
    *count = (uint32_t)value;
    return true;
}
