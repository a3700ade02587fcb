// Shared helpers for autograd/nn tests.
#pragma once

#include <gtest/gtest.h>

#include "autograd/gradcheck.h"

namespace cotreg::ag::testing {

// Gradcheck with the default double tolerances; prints the report on failure.
inline void expect_gradcheck(const GradFn& f, std::vector<TensorD> inputs, GradcheckOptions opt = {}) {
  GradcheckResult r = gradcheck(f, std::move(inputs), opt);
  EXPECT_TRUE(r.ok) << r.report;
  EXPECT_GT(r.checked, 0) << r.report;
}

}  // namespace cotreg::ag::testing
