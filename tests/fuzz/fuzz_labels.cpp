// libFuzzer target: see imutext::fuzz::labels_one in tests/fuzz/targets.h.
#include "tests/fuzz/targets.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return imutext::fuzz::labels_one(data, size);
}
