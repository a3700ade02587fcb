#include "common/memory.h"

#include <gtest/gtest.h>

#include <cmath>
#include <unistd.h>

namespace cotreg {
namespace {

TEST(Memory, CgroupLimitTextsParseToBytesOrNoLimit) {
  EXPECT_EQ(memory_limit_parse("4294967296\n"), 4294967296.0);  // v2 or v1, a limit
  EXPECT_EQ(memory_limit_parse("9223372036854771712\n"), 9223372036854771712.0);  // v1 unlimited: huge
  EXPECT_TRUE(std::isinf(memory_limit_parse("max\n")));  // v2 unlimited
  EXPECT_TRUE(std::isinf(memory_limit_parse("")));
  EXPECT_TRUE(std::isinf(memory_limit_parse("0\n")));
  EXPECT_TRUE(std::isinf(memory_limit_parse("12k\n")));  // not a byte count
}

TEST(Memory, AvailableIsAtMostThePhysicalMemory) {
  const double physical = double(sysconf(_SC_PHYS_PAGES)) * double(sysconf(_SC_PAGESIZE));
  const double available = memory_available_bytes();
  EXPECT_GT(available, 1e8);
  EXPECT_LE(available, physical);
}

}  // namespace
}  // namespace cotreg
