/* check.h - minimal assertions for the board driver tests: print the
 * failing expression with file:line and count failures. */
#ifndef BOARD_CHECK_H
#define BOARD_CHECK_H

#include <stdio.h>

extern int g_failures;
extern int g_checks;

#define CHECK(cond)                                                                  \
    do {                                                                             \
        g_checks++;                                                                  \
        if (!(cond)) {                                                               \
            g_failures++;                                                            \
            fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond); \
        }                                                                            \
    } while (0)

#define CHECK_EQ(a, b)                                                                        \
    do {                                                                                      \
        long long va_ = (long long)(a), vb_ = (long long)(b);                                 \
        g_checks++;                                                                           \
        if (va_ != vb_) {                                                                     \
            g_failures++;                                                                     \
            fprintf(stderr, "%s:%d: CHECK_EQ failed: %s == %s (%lld vs %lld, 0x%llx vs 0x%llx)\n", \
                    __FILE__, __LINE__, #a, #b, va_, vb_, (unsigned long long)va_,            \
                    (unsigned long long)vb_);                                                 \
        }                                                                                     \
    } while (0)

#define TEST_MAIN_END(name)                                                     \
    do {                                                                        \
        printf("%s: %d checks, %d failures\n", name, g_checks, g_failures);     \
        return g_failures == 0 ? 0 : 1;                                         \
    } while (0)

#endif
