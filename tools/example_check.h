/* The C examples' error handling: a call that does not return IMUTEXT_OK prints the
 * call, its status and imutext_last_error(), and makes main() return 1. */
#ifndef IMUTEXT_EXAMPLE_CHECK_H
#define IMUTEXT_EXAMPLE_CHECK_H
#include <stdio.h>

#include "imutext/imutext.h"

#define CHECK(call)                                                                  \
  do {                                                                               \
    imutext_status s_ = (call);                                                      \
    if (s_ != IMUTEXT_OK) {                                                          \
      fprintf(stderr, "%s failed (%d): %s\n", #call, (int)s_, imutext_last_error()); \
      return 1;                                                                      \
    }                                                                                \
  } while (0)

#endif
