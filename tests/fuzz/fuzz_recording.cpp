// libFuzzer target: see imutext::fuzz::recording_one in tests/fuzz/targets.h.
#include "tests/fuzz/targets.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return imutext::fuzz::recording_one(data, size);
}
