/* Saturating event counters: a counter stops at its maximum instead of wrapping round to a
 * small, misleading number. */
#ifndef ARMPOSE_SATURATING_H
#define ARMPOSE_SATURATING_H

#include <stdint.h>

static inline void saturating_add(uint32_t *counter, uint32_t amount)
{
    *counter = *counter > UINT32_MAX - amount ? UINT32_MAX : *counter + amount;
}

#endif
