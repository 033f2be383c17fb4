/* What every fuzz target shares: the libFuzzer entry point (also called by
 * fuzz_file_driver.c in the gcc replay build) and a check that stops the run.
 *
 * A broken invariant aborts rather than returning an error, so that libFuzzer saves the
 * input as a crash and the replay driver exits non-zero, both with the message first. */
#ifndef ARMPOSE_FUZZ_TARGET_H
#define ARMPOSE_FUZZ_TARGET_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

#define FUZZ_CHECK(cond)                                                                 \
    do {                                                                                 \
        if (!(cond)) {                                                                   \
            fprintf(stderr, "%s:%d: invariant failed: %s\n", __FILE__, __LINE__, #cond); \
            abort();                                                                     \
        }                                                                                \
    } while (0)

/* FUZZ_CHECK for the targets that run a sequence: the message names the step (from 0) at
 * which the invariant broke, so that a crash says where in its input to look. */
#define FUZZ_CHECK_STEP(cond, step)                                                          \
    do {                                                                                     \
        if (!(cond)) {                                                                       \
            fprintf(stderr, "%s:%d: invariant failed at step %lu: %s\n", __FILE__, __LINE__, \
                    (unsigned long)(step), #cond);                                           \
            abort();                                                                         \
        }                                                                                    \
    } while (0)

/* The input as a stream: a read past the end yields zeros, so any length is an input. */
typedef struct {
    const uint8_t *data;
    size_t size;
    size_t at;
} fuzz_input_t;

static inline int fuzz_more(const fuzz_input_t *in)
{
    return in->at < in->size;
}

static inline uint8_t fuzz_u8(fuzz_input_t *in)
{
    return in->at < in->size ? in->data[in->at++] : 0u;
}

static inline uint32_t fuzz_u32(fuzz_input_t *in)
{
    uint32_t v = fuzz_u8(in);
    v |= (uint32_t)fuzz_u8(in) << 8;
    v |= (uint32_t)fuzz_u8(in) << 16;
    v |= (uint32_t)fuzz_u8(in) << 24;
    return v;
}

#endif
