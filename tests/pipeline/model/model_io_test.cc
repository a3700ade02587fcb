#include "pipeline/model/model_io.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <cstring>

#include "../test_util.h"
#include "common/check.h"
#include "tests/pipeline/model/tiny_config.h"

namespace cotreg {
namespace {

// A retuned file holds the same tensors bit for bit and the overridden OT config; nothing else in
// the config moves.
TEST(ModelIo, RetuneStoresTheOtOverrideAndKeepsTheWeights) {
  const std::string in = test::temp_path("retune_in.bin"), out = test::temp_path("retune_out.bin");
  const CotregModel model = cotreg_model_make(test::tiny_cotreg_config());
  cotreg_model_save(in, model);
  cotreg_model_retune(in, nlohmann::json::parse(R"({"coarse_ot": {"tau": 0.05}, "fine_ot": {"tau": 0.05, "eps": 0.01}})"), out);
  const CotregModel a = cotreg_model_load(in), b = cotreg_model_load(out);
  EXPECT_EQ(b.config.coarse_ot.tau, 0.05);
  EXPECT_EQ(b.config.fine_ot.tau, 0.05);
  EXPECT_EQ(b.config.fine_ot.eps, 0.01);
  EXPECT_EQ(b.config.coarse_ot.eps, a.config.coarse_ot.eps);
  const nn::NamedParams sa = cotreg_model_state(a), sb = cotreg_model_state(b);
  ASSERT_EQ(sa.size(), sb.size());
  for (size_t k = 0; k < sa.size(); ++k) {
    EXPECT_EQ(sa.names[k], sb.names[k]);
    ASSERT_EQ(sa.tensors[k].numel(), sb.tensors[k].numel());
    EXPECT_EQ(0, std::memcmp(sa.tensors[k].data(), sb.tensors[k].data(), sizeof(float) * sa.tensors[k].numel())) << sa.names[k];
  }
  // inner_tol cannot live in a model file; a bad key is refused; neither writes the output.
  std::remove(out.c_str());
  EXPECT_THROW(cotreg_model_retune(in, nlohmann::json::parse(R"({"fine_ot": {"inner_tol": 1e-6}})"), out), Error);
  EXPECT_THROW(cotreg_model_retune(in, nlohmann::json::parse(R"({"patch_k": 8})"), out), Error);
  EXPECT_THROW(cotreg_model_load(out), Error);
  std::remove(in.c_str());
}

}  // namespace
}  // namespace cotreg
