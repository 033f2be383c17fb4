/* Decimal text to double and back: see number_text.h. */
#include "number_text.h"

#include <float.h>
#include <math.h>
#include <string.h>

/* Everything below assumes IEEE 754 binary64 doubles, stored in the byte order of a
 * uint64_t (true on x86-64 and on the Cortex-M4F). */
typedef char
    number_text_needs_binary64[(FLT_RADIX == 2 && DBL_MANT_DIG == 53 && DBL_MAX_EXP == 1024 &&
                                DBL_MIN_EXP == -1021 && sizeof(double) == sizeof(uint64_t))
                                   ? 1
                                   : -1];

#define FRACTION_BITS 52
#define FRACTION_MASK ((UINT64_C(1) << FRACTION_BITS) - 1u)
#define HIDDEN_BIT (UINT64_C(1) << FRACTION_BITS)
#define INFINITY_BITS UINT64_C(0x7ff0000000000000)
/* A double m * 2^k with a 53-bit integer m: k = biased exponent - EXPONENT_OFFSET. */
#define EXPONENT_OFFSET 1075
#define SUBNORMAL_EXPONENT (-1074)

#define TWO_POW_52 4503599627370496.0
#define TWO_POW_53 (UINT64_C(1) << 53)
#define TWO_POW_64 18446744073709551616.0

/* Significant digits that fit a uint64_t exactly (10^19 - 1 < 2^64). */
#define HEAD_DIGITS_MAX 19u
/* Exponents and digit-position counts saturate here: far beyond 0 and inf, and far below
 * overflowing a 32-bit long when added. */
#define EXPONENT_LIMIT 100000000L

/* Exactly representable powers of ten: 10^22 is the largest (5^22 < 2^53). */
static const double exact_pow10[23] = {
    1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,  1e8,  1e9,  1e10, 1e11,
    1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
};
static const uint32_t pow10_u32[10] = {1u,      10u,      100u,      1000u,      10000u,
                                       100000u, 1000000u, 10000000u, 100000000u, 1000000000u};
static const uint32_t pow5_u32[14] = {1u,       5u,        25u,        125u,       625u,
                                      3125u,    15625u,    78125u,     390625u,    1953125u,
                                      9765625u, 48828125u, 244140625u, 1220703125u};

static double double_from_bits(uint64_t bits)
{
    double value;
    memcpy(&value, &bits, sizeof value);
    return value;
}

static uint64_t bits_from_double(double value)
{
    uint64_t bits;
    memcpy(&bits, &value, sizeof bits);
    return bits;
}

static bool is_digit(char c)
{
    return c >= '0' && c <= '9';
}

int number_text_hex_digit(char c)
{
    if (is_digit(c)) {
        return c - '0';
    }
    if (c >= 'a' && c <= 'f') {
        return c - 'a' + 10;
    }
    if (c >= 'A' && c <= 'F') {
        return c - 'A' + 10;
    }
    return -1;
}

/* True if text[0, length) starts with the lower-case `word` in any case. */
static bool starts_with_word(const char *text, size_t length, const char *word)
{
    size_t i;
    for (i = 0; word[i] != '\0'; i++) {
        char c;
        if (i == length) {
            return false;
        }
        c = text[i];
        if (c >= 'A' && c <= 'Z') {
            c = (char)(c - 'A' + 'a');
        }
        if (c != word[i]) {
            return false;
        }
    }
    return true;
}

/* The digits of an exponent, saturated at EXPONENT_LIMIT; returns where they stop. */
static const char *scan_exponent_digits(const char *p, const char *end, long *exponent)
{
    long value = 0;
    for (; p < end && is_digit(*p); p++) {
        if (value < EXPONENT_LIMIT) {
            value = value * 10 + (*p - '0');
        }
    }
    *exponent = value;
    return p;
}

/* After a significand at p: an exponent introduced by `marker` (e or p, either case) with
 * at least one digit is consumed and added to *power; anything else is left alone. */
static const char *scan_exponent(const char *p, const char *end, char marker, long *power)
{
    const char *q = p;
    bool negative = false;
    long exponent;
    if (q == end || (*q != marker && *q != (char)(marker - 'a' + 'A'))) {
        return p;
    }
    q++;
    if (q < end && (*q == '+' || *q == '-')) {
        negative = *q == '-';
        q++;
    }
    if (q == end || !is_digit(*q)) {
        return p; /* "1e", "1e+": the number ends before the e */
    }
    q = scan_exponent_digits(q, end, &exponent);
    *power += negative ? -exponent : exponent;
    return q;
}

/* ---------------------------------------------------------------------------------------
 * Big integers for the exact cases: non-negative, base 2^32, little-endian.
 *
 * Sizes. Parsing compares D * 10^p (D the significand, at most NUMBER_TEXT_DIGITS_MAX digits,
 * so below 2^1329) with a halfway point (2m + 1) * 2^(k-1), m < 2^53, after both are made
 * integers with a common power of two. For p >= 0 both sides are below about 2^1030 (the
 * value is below 10^309). For p < 0 (p >= -723, or the value is 0 without comparison) the
 * larger side is about (2m + 1) * 5^-p < 2^54 * 2^1679, within a few bits. Formatting
 * prints integers below 2^1024. 2048 bits leave a margin of 300; an operation that would
 * still exceed it sets `overflow` instead of writing past the end. */

#define BIG_WORDS 64u

typedef struct {
    uint32_t word[BIG_WORDS];
    unsigned used; /* word[used - 1] != 0, or used == 0 for zero */
    bool overflow;
} big_t;

static void big_set(big_t *b, uint64_t value)
{
    b->used = 0;
    b->overflow = false;
    while (value != 0) {
        b->word[b->used++] = (uint32_t)value;
        value >>= 32;
    }
}

/* b = b * factor + addend */
static void big_mul_add(big_t *b, uint32_t factor, uint32_t addend)
{
    uint64_t carry = addend;
    unsigned i;
    for (i = 0; i < b->used; i++) {
        uint64_t t = (uint64_t)b->word[i] * factor + carry;
        b->word[i] = (uint32_t)t;
        carry = t >> 32;
    }
    if (carry != 0) {
        if (b->used == BIG_WORDS) {
            b->overflow = true;
            return;
        }
        b->word[b->used++] = (uint32_t)carry;
    }
}

static void big_mul_pow5(big_t *b, unsigned long exponent)
{
    while (exponent >= 13u && !b->overflow) {
        big_mul_add(b, pow5_u32[13], 0u);
        exponent -= 13u;
    }
    if (exponent > 0u) {
        big_mul_add(b, pow5_u32[exponent], 0u);
    }
}

static void big_shift_left(big_t *b, unsigned long bits)
{
    unsigned long words = bits / 32u;
    unsigned shift = (unsigned)(bits % 32u);
    unsigned i;
    uint32_t spill;

    if (b->used == 0 || bits == 0) {
        return;
    }
    spill = shift > 0 ? b->word[b->used - 1] >> (32u - shift) : 0u;
    if (words > BIG_WORDS || b->used + words + (spill != 0 ? 1u : 0u) > BIG_WORDS) {
        b->overflow = true;
        return;
    }
    if (spill != 0) {
        b->word[b->used + words] = spill;
    }
    for (i = b->used - 1; i > 0; i--) {
        b->word[i + words] =
            shift > 0 ? b->word[i] << shift | b->word[i - 1] >> (32u - shift) : b->word[i];
    }
    b->word[words] = b->word[0] << shift;
    for (i = 0; i < words; i++) {
        b->word[i] = 0;
    }
    b->used += (unsigned)words + (spill != 0 ? 1u : 0u);
}

static int big_compare(const big_t *a, const big_t *b)
{
    unsigned i;
    if (a->used != b->used) {
        return a->used > b->used ? 1 : -1;
    }
    for (i = a->used; i-- > 0;) {
        if (a->word[i] != b->word[i]) {
            return a->word[i] > b->word[i] ? 1 : -1;
        }
    }
    return 0;
}

/* b = b / divisor; returns the remainder. */
static uint32_t big_divide_small(big_t *b, uint32_t divisor)
{
    uint64_t remainder = 0;
    unsigned i;
    for (i = b->used; i-- > 0;) {
        uint64_t current = remainder << 32 | b->word[i];
        b->word[i] = (uint32_t)(current / divisor);
        remainder = current % divisor;
    }
    while (b->used > 0 && b->word[b->used - 1] == 0) {
        b->used--;
    }
    return (uint32_t)remainder;
}

/* ---------------------------------------------------------------------------------------
 * Binary significand to double */

/* m * 2^exponent2 (plus a non-zero amount below the last bit of m when `sticky`) rounded to
 * the nearest double, ties to even: the bit pattern. `sticky` needs m >= 2^56, so that the
 * dropped bits include the rounding bit. */
static uint64_t round_binary(uint64_t m, long exponent2, bool sticky)
{
    int bit_length = 0;
    long top;
    long lowest;
    long drop;
    uint64_t kept;
    uint64_t rest;
    uint64_t half;
    uint64_t bits;

    if (m == 0) {
        return 0;
    }
    while (bit_length < 64 && (m >> bit_length) != 0) {
        bit_length++;
    }
    top = exponent2 + bit_length - 1; /* value in [2^top, 2^(top+1)) */
    if (top > 1023) {
        return INFINITY_BITS;
    }
    /* The weight of the last bit the double keeps. */
    lowest = top - FRACTION_BITS > SUBNORMAL_EXPONENT ? top - FRACTION_BITS : SUBNORMAL_EXPONENT;
    drop = lowest - exponent2;
    if (drop <= 0) {
        kept = m << -drop; /* exact: at most 53 bits */
    } else {
        if (drop < 64) {
            kept = m >> drop;
            rest = m & ((UINT64_C(1) << drop) - 1u);
            half = UINT64_C(1) << (drop - 1);
        } else {
            kept = 0;
            rest = m;
            /* drop > 64: m < 2^64 is below half the kept unit and rounds down to 0. */
            half = drop == 64 ? UINT64_C(1) << 63 : 0;
        }
        if (half != 0 && (rest > half || (rest == half && (sticky || (kept & 1u) != 0)))) {
            kept++; /* may carry into the next binade: still right */
        }
    }
    /* kept * 2^lowest: a normal kept has its hidden bit at 2^52, which adds the one the
     * biased exponent (lowest + 1075) needs over lowest + 1074; a subnormal has lowest =
     * -1074 and kept < 2^52. */
    bits = ((uint64_t)(lowest - SUBNORMAL_EXPONENT) << FRACTION_BITS) + kept;
    return bits >= INFINITY_BITS ? INFINITY_BITS : bits;
}

/* ---------------------------------------------------------------------------------------
 * Decimal significand to double */

typedef struct {
    const char *begin; /* the significand's text: digits and at most one '.' */
    const char *end;
    unsigned significant; /* digits from the first non-zero one */
    uint64_t head;        /* the first HEAD_DIGITS_MAX of them */
    unsigned head_digits;
    long power; /* value = (all significant digits) * 10^power */
} decimal_t;

/* Digits from p on, with the first HEAD_DIGITS_MAX significant ones accumulated into *head;
 * *significant counts them all. Returns where the digits stop. */
static const char *scan_digits(const char *p, const char *end, uint64_t *head, size_t *significant)
{
    if (*significant == 0) {
        while (p < end && *p == '0') {
            p++; /* leading zeros carry no information */
        }
    }
    for (; p < end && is_digit(*p); p++) {
        if (*significant < HEAD_DIGITS_MAX) {
            *head = *head * 10u + (uint64_t)(*p - '0');
        }
        (*significant)++;
    }
    return p;
}

/* [digits][.digits] with at least one digit, then an optional exponent. Returns where the
 * number stops, or NULL if there is no digit or more than NUMBER_TEXT_DIGITS_MAX
 * significant ones. */
static const char *scan_decimal(const char *p, const char *end, decimal_t *d)
{
    const char *digits_begin = p;
    uint64_t head = 0;
    size_t significant = 0;
    bool any_digit;

    d->begin = p;
    d->power = 0;
    p = scan_digits(p, end, &head, &significant);
    any_digit = p != digits_begin;
    if (p < end && *p == '.') {
        const char *fraction = ++p;
        size_t places;
        p = scan_digits(p, end, &head, &significant);
        places = (size_t)(p - fraction);
        any_digit = any_digit || places > 0;
        d->power = places < (size_t)EXPONENT_LIMIT ? -(long)places : -EXPONENT_LIMIT;
    }
    if (!any_digit || significant > NUMBER_TEXT_DIGITS_MAX) {
        return NULL;
    }
    d->end = p;
    d->head = head;
    d->significant = (unsigned)significant;
    d->head_digits = significant < HEAD_DIGITS_MAX ? (unsigned)significant : HEAD_DIGITS_MAX;
    return scan_exponent(p, end, 'e', &d->power);
}

/* value * 10^power in a few correctly rounded steps, within a few ulps: the start of the
 * exact search. For a negative power the remainder comes first, so that only the last
 * division can enter the subnormal range. */
static double scale_by_pow10(double value, long power)
{
    if (power < 0) {
        long steps = -power;
        value /= exact_pow10[steps % 22];
        for (steps -= steps % 22; steps > 0; steps -= 22) {
            value /= exact_pow10[22];
        }
    } else {
        value *= exact_pow10[power % 22];
        for (power -= power % 22; power > 0; power -= 22) {
            value *= exact_pow10[22];
        }
    }
    return value;
}

/* Sign of digits * 10^power - h, h the halfway point between the positive double `bits`
 * and the next one up, (2m + 1) * 2^(k-1). */
static int compare_with_halfway(const big_t *digits, long power, uint64_t bits, bool *overflow)
{
    uint64_t biased = bits >> FRACTION_BITS;
    uint64_t m = bits & FRACTION_MASK;
    long k = SUBNORMAL_EXPONENT;
    big_t lhs = *digits;
    big_t rhs;
    long lhs_two = 0; /* powers of two still owed to each side */
    long rhs_two;
    long common;

    if (biased != 0) {
        m |= HIDDEN_BIT;
        k = (long)biased - EXPONENT_OFFSET;
    }
    big_set(&rhs, 2u * m + 1u);
    rhs_two = k - 1;
    if (power >= 0) { /* digits * 5^p * 2^p */
        big_mul_pow5(&lhs, (unsigned long)power);
        lhs_two = power;
    } else { /* both sides times 10^-p */
        big_mul_pow5(&rhs, (unsigned long)-power);
        rhs_two -= power;
    }
    common = lhs_two < rhs_two ? lhs_two : rhs_two;
    big_shift_left(&lhs, (unsigned long)(lhs_two - common));
    big_shift_left(&rhs, (unsigned long)(rhs_two - common));
    if (lhs.overflow || rhs.overflow) {
        *overflow = true;
        return 0;
    }
    return big_compare(&lhs, &rhs);
}

/* The correctly rounded double of digits * 10^power, from a guess within a few ulps: step
 * by one ulp while the exact value lies beyond a halfway point. */
static uint64_t nearest_bits(const big_t *digits, long power, uint64_t bits, bool *overflow)
{
    int c = compare_with_halfway(digits, power, bits, overflow);
    if (c > 0) {
        do {
            bits++;
            if (bits == INFINITY_BITS) {
                return bits;
            }
            c = compare_with_halfway(digits, power, bits, overflow);
        } while (c > 0 && !*overflow);
        return c == 0 ? bits + (bits & 1u) : bits;
    }
    if (c == 0) {
        return bits + (bits & 1u); /* a tie: the even neighbour */
    }
    while (bits > 0 && !*overflow) {
        c = compare_with_halfway(digits, power, bits - 1u, overflow);
        if (c > 0) {
            break;
        }
        if (c == 0) {
            return bits - (bits & 1u);
        }
        bits--;
    }
    return bits;
}

/* The magnitude of a scanned decimal; false only if a big integer would overflow (the
 * sizes above say it cannot). */
static bool decimal_to_double(const decimal_t *d, double *value)
{
    long lead;
    uint64_t head = d->head;
    long power = d->power;
    big_t digits;
    const char *p;
    uint32_t chunk = 0;
    unsigned chunk_digits = 0;
    bool overflow = false;
    uint64_t guess;

    if (d->significant == 0) {
        *value = 0.0;
        return true;
    }
    /* The usual forms: one correctly rounded operation on exact operands. */
    if (d->significant <= HEAD_DIGITS_MAX && head <= TWO_POW_53) {
        if (power >= 0 && power <= 22) {
            *value = (double)head * exact_pow10[power];
            return true;
        }
        if (power < 0 && power >= -22) {
            *value = (double)head / exact_pow10[-power];
            return true;
        }
        if (power > 22 && power <= 22 + 15) {
            /* A short significand with a large exponent (12e30): shift the excess digits
             * into the significand while it stays exact, then one exact-power multiply. */
            while (power > 22 && head < TWO_POW_53 / 10u) {
                head *= 10u;
                power--;
            }
            if (power == 22) {
                *value = (double)head * exact_pow10[22];
                return true;
            }
            head = d->head;
            power = d->power;
        }
    }

    lead = power + (long)d->significant - 1; /* value in [10^lead, 10^(lead+1)) */
    if (lead > 308) {
        *value = HUGE_VAL; /* >= 10^309 > DBL_MAX */
        return true;
    }
    if (lead < -324) {
        *value = 0.0; /* < 10^-324, below half the least subnormal */
        return true;
    }

    big_set(&digits, 0u);
    for (p = d->begin; p < d->end; p++) {
        if (*p == '.' || (digits.used == 0 && chunk_digits == 0 && *p == '0')) {
            continue;
        }
        chunk = chunk * 10u + (uint32_t)(*p - '0');
        if (++chunk_digits == 9u) {
            big_mul_add(&digits, pow10_u32[9], chunk);
            chunk = 0;
            chunk_digits = 0;
        }
    }
    if (chunk_digits > 0) {
        big_mul_add(&digits, pow10_u32[chunk_digits], chunk);
    }
    if (digits.overflow) {
        return false;
    }

    guess = bits_from_double(
        scale_by_pow10((double)head, power + (long)(d->significant - d->head_digits)));
    if (guess >= INFINITY_BITS) {
        guess = INFINITY_BITS - 1u; /* the largest finite double */
    }
    guess = nearest_bits(&digits, power, guess, &overflow);
    *value = double_from_bits(guess);
    return !overflow;
}

/* ---------------------------------------------------------------------------------------
 * Hexadecimal significand to double */

/* After "0x": hexdigits[.hexdigits] with at least one digit, then an optional binary
 * exponent. Returns where it stops, or NULL if there is no digit. */
static const char *scan_hex(const char *p, const char *end, double *value)
{
    uint64_t m = 0;
    unsigned stored = 0; /* significant hex digits in m: 15 keep m >= 2^56 */
    bool sticky = false;
    bool any_digit = false;
    bool fraction = false;
    long exponent2 = 0;

    for (; p < end; p++) {
        int digit;
        if (*p == '.' && !fraction) {
            fraction = true;
            continue;
        }
        digit = number_text_hex_digit(*p);
        if (digit < 0) {
            break;
        }
        any_digit = true;
        if (m == 0 && digit == 0) {
            if (fraction && exponent2 > -EXPONENT_LIMIT) {
                exponent2 -= 4;
            }
            continue;
        }
        if (stored < 15u) {
            m = m << 4 | (uint64_t)digit;
            stored++;
            if (fraction && exponent2 > -EXPONENT_LIMIT) {
                exponent2 -= 4;
            }
        } else {
            sticky = sticky || digit != 0;
            if (!fraction && exponent2 < EXPONENT_LIMIT) {
                exponent2 += 4;
            }
        }
    }
    if (!any_digit) {
        return NULL;
    }
    p = scan_exponent(p, end, 'p', &exponent2);
    *value = double_from_bits(round_binary(m, exponent2, sticky));
    return p;
}

/* ---------------------------------------------------------------------------------------
 * Parsing */

size_t number_text_scan_double(const char *text, size_t length, double *value)
{
    const char *p = text;
    const char *const end = text + length;
    bool negative = false;
    double magnitude;

    if (p < end && (*p == '+' || *p == '-')) {
        negative = *p == '-';
        p++;
    }
    if (p == end) {
        return 0;
    }
    if (is_digit(*p) || *p == '.') {
        const char *stop = NULL;
        decimal_t decimal;
        if (*p == '0' && end - p >= 2 && (p[1] == 'x' || p[1] == 'X')) {
            stop = scan_hex(p + 2, end, &magnitude);
        }
        if (stop == NULL) { /* not hex ("0x" alone is the number 0) */
            stop = scan_decimal(p, end, &decimal);
            if (stop == NULL || !decimal_to_double(&decimal, &magnitude)) {
                return 0;
            }
        }
        p = stop;
    } else if (starts_with_word(p, (size_t)(end - p), "inf")) {
        p += starts_with_word(p, (size_t)(end - p), "infinity") ? 8 : 3;
        magnitude = HUGE_VAL;
    } else if (starts_with_word(p, (size_t)(end - p), "nan")) {
        const char *q = p + 3;
        p = q;
        if (q < end && *q == '(') {
            for (q++; q < end && (is_digit(*q) || *q == '_' || (*q >= 'a' && *q <= 'z') ||
                                  (*q >= 'A' && *q <= 'Z'));
                 q++) {
            }
            if (q < end && *q == ')') {
                p = q + 1; /* nan(chars); without the ')' only "nan" is a number */
            }
        }
        magnitude = (double)NAN;
    } else {
        return 0;
    }
    *value = negative ? -magnitude : magnitude;
    return (size_t)(p - text);
}

bool number_text_parse_double(const char *text, size_t length, double *value)
{
    double result;
    if (length == 0 || number_text_scan_double(text, length, &result) != length) {
        return false;
    }
    *value = result;
    return true;
}

/* ---------------------------------------------------------------------------------------
 * Formatting */

static const char digit_pairs[] =
    "00010203040506070809101112131415161718192021222324252627282930313233343536373839"
    "40414243444546474849505152535455565758596061626364656667686970717273747576777879"
    "8081828384858687888990919293949596979899";

size_t number_text_format_unsigned(char *out, uint64_t value)
{
    char digits[NUMBER_TEXT_UNSIGNED_MAX];
    size_t count = 0;
    size_t length = 0;
    do {
        digits[count++] = (char)('0' + (int)(value % 10u));
        value /= 10u;
    } while (value > 0);
    while (count > 0) {
        out[length++] = digits[--count];
    }
    return length;
}

/* `count` digits of value, zero-padded, ending just before `end`. */
static void put_digits_backwards(char *end, uint32_t value, unsigned count)
{
    while (count >= 2) {
        uint32_t pair = value % 100u;
        value /= 100u;
        end -= 2;
        memcpy(end, digit_pairs + 2u * pair, 2);
        count -= 2;
    }
    if (count > 0) {
        end[-1] = (char)('0' + (int)(value % 10u));
    }
}

/* Nearest integer, ties to even, for |x| < 2^52: adding and removing 2^52 leaves no
 * fraction bits, where double arithmetic is not carried out in wider registers. */
static double round_to_integer(double x)
{
#if defined(FLT_EVAL_METHOD) && FLT_EVAL_METHOD == 0
    return x >= 0.0 ? (x + TWO_POW_52) - TWO_POW_52 : (x - TWO_POW_52) + TWO_POW_52;
#else
    return nearbyint(x);
#endif
}

/* a * b - p exactly, p = fl(a * b), for operands far from overflow and underflow (Dekker's
 * product with Veltkamp's split): what fma(a, b, -p) gives, without fma, which newlib does
 * not compute exactly on every target. */
static double product_error(double a, double b, double p)
{
    const double split = 134217729.0; /* 2^27 + 1 */
    double ca = split * a;
    double a_high = ca - (ca - a);
    double a_low = a - a_high;
    double cb = split * b;
    double b_high = cb - (cb - b);
    double b_low = b - b_high;
    return ((a_high * b_high - p) + a_high * b_low + a_low * b_high) + a_low * b_low;
}

/* fraction * scale (fraction in [0, 1), scale = 10^1..10^9) rounded to the nearest integer,
 * ties to even, on the exact product as printf rounds it. The product is below 2^30, so
 * its rounding error is below half its fraction's resolution and only an apparent tie
 * (a fraction of exactly 0.5) can be on the wrong side; the exact error of the product
 * says which side. Such a tie needs fraction >= 0.5 / scale, far from underflow. */
static uint32_t scaled_fraction(double fraction, double scale)
{
    double product = fraction * scale;
    double rounded = round_to_integer(product);
    double excess = product - rounded; /* exact (Sterbenz) */
    if (excess == 0.5 || excess == -0.5) {
        double error = product_error(fraction, scale, product);
        if (excess == 0.5 && error > 0.0) {
            rounded += 1.0;
        } else if (excess == -0.5 && error < 0.0) {
            rounded -= 1.0;
        }
    }
    return (uint32_t)rounded;
}

/* An integer-valued magnitude >= 2^64 (up to DBL_MAX): m * 2^k exactly, in decimal. */
static size_t format_big_integer(char *out, double magnitude)
{
    uint64_t bits = bits_from_double(magnitude);
    big_t number;
    uint32_t chunks[(NUMBER_TEXT_FIXED_MAX + 8u) / 9u];
    size_t count = 0;
    size_t length;

    big_set(&number, (bits & FRACTION_MASK) | HIDDEN_BIT);
    big_shift_left(&number, (unsigned long)((long)(bits >> FRACTION_BITS) - EXPONENT_OFFSET));
    while (number.used > 0) {
        chunks[count++] = big_divide_small(&number, pow10_u32[9]);
    }
    length = number_text_format_unsigned(out, chunks[--count]);
    while (count > 0) {
        put_digits_backwards(out + length + 9u, chunks[--count], 9u);
        length += 9u;
    }
    return length;
}

size_t number_text_format_fixed(char *out, double value, unsigned decimals)
{
    size_t length = 0;
    double magnitude;
    uint64_t integer;
    double fraction;
    uint32_t scaled;

    if (!isfinite(value)) {
        memcpy(out, "nan", 3);
        return 3;
    }
    if (decimals > NUMBER_TEXT_DECIMALS_MAX) {
        decimals = NUMBER_TEXT_DECIMALS_MAX;
    }
    if (signbit(value)) {
        out[length++] = '-'; /* printf keeps the sign of -0.0 and of -0.0000000001 */
    }
    magnitude = fabs(value);
    if (!(magnitude < TWO_POW_64)) {
        /* An integer (the last fraction bit is worth 2^12): its digits, then zeros. */
        length += format_big_integer(out + length, magnitude);
        if (decimals > 0) {
            out[length++] = '.';
            memset(out + length, '0', decimals);
            length += decimals;
        }
        return length;
    }
    /* Integer and fraction parts, both exact; rounding the fraction alone keeps every
     * product below 2^30, where the double product decides the rounding correctly. */
    integer = (uint64_t)magnitude;
    fraction = magnitude - (double)integer;
    if (decimals == 0) {
        /* A fraction of exactly 0.5 rounds to the even integer. */
        integer += fraction > 0.5 || (fraction == 0.5 && (integer & 1u) != 0) ? 1u : 0u;
        return length + number_text_format_unsigned(out + length, integer);
    }
    scaled = scaled_fraction(fraction, exact_pow10[decimals]);
    if (scaled == pow10_u32[decimals]) {
        integer++; /* 0.9999999996 -> 1.000000000; only below 2^52 */
        scaled = 0;
    }
    length += number_text_format_unsigned(out + length, integer);
    out[length++] = '.';
    put_digits_backwards(out + length + decimals, scaled, decimals);
    return length + decimals;
}
