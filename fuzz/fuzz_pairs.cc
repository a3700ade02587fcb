// libFuzzer target for the pairs parser (see fuzz_targets.h). Build: -DCOTREG_FUZZ=ON with clang.
#include "fuzz/fuzz_targets.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  cotreg::fuzz::run_one(cotreg::fuzz::parse_pairs, data, size);
  return 0;
}
