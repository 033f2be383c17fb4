/* ARMPOSE_CHECK_RESULT marks a function whose result says whether it did its job (a HAL call,
 * an *_init, a settings save, a decoder): a caller that drops it has a bug, or says so with a
 * (void) cast, the deliberate discard.
 *
 * clang honours that cast; GCC warns through it as well (its bug 66425), so the attribute is
 * clang's alone and the gcc builds see nothing. `make check-results` compiles the tree with
 * clang and -Werror for it (tests/python/test_check_results.py, in make check and test). */
#ifndef ARMPOSE_CHECK_RESULT_H
#define ARMPOSE_CHECK_RESULT_H

#if defined(__clang__)
#define ARMPOSE_CHECK_RESULT __attribute__((warn_unused_result))
#else
#define ARMPOSE_CHECK_RESULT
#endif

#endif
