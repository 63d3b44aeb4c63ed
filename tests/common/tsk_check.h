/* Minimal check macros shared by the C and C++ tests: count, report the failing expression,
 * and end with the plain "N passed, N failed" line. */
#ifndef TSK_CHECK_H
#define TSK_CHECK_H

#include <stdio.h>

static int tsk_checks_passed = 0, tsk_checks_failed = 0;

#define CHECK(cond)                                                               \
  do {                                                                            \
    if (cond) {                                                                   \
      ++tsk_checks_passed;                                                        \
    } else {                                                                      \
      ++tsk_checks_failed;                                                        \
      fprintf(stderr, "%s:%d: check failed: %s\n", __FILE__, __LINE__, #cond);    \
    }                                                                             \
  } while (0)

/* Prints the summary line; returns the process exit code. */
static int tsk_check_summary(void) {
  printf("%d passed, %d failed\n", tsk_checks_passed, tsk_checks_failed);
  return tsk_checks_failed == 0 ? 0 : 1;
}

#endif
