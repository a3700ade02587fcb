#include "pipeline/model/model_io.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <cstring>

#include "../test_util.h"
#include "common/check.h"
#include "pipeline/io/file_util.h"
#include "pipeline/model/config_json.h"
#include "tests/error_message.h"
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
  EXPECT_THROW(cotreg_model_retune(in, nlohmann::json::parse(R"({"coarse_ot": {"inner_tol": 1e-6}})"), out), Error);
  EXPECT_THROW(cotreg_model_retune(in, nlohmann::json::parse(R"({"patch_k": 8})"), out), Error);
  EXPECT_THROW(cotreg_model_load(out), Error);
  std::remove(in.c_str());
}

// A checkpoint that cannot rebuild its model: the error names the file and what is wrong.
TEST(ModelIo, ACheckpointWithABadConfigOrAMissingTensorIsNamed) {
  const CotregModel model = cotreg_model_make(test::tiny_cotreg_config());
  const std::string config = cotreg_config_to_json(model.config).dump();
  const auto error = [](const nn::Checkpoint& ckpt) {
    return test::error_message([&] { cotreg_model_from_checkpoint(ckpt, "m.bin"); });
  };
  nn::Checkpoint ok = nn::checkpoint_capture(cotreg_model_state(model), nullptr, 0, 0, config, "");
  EXPECT_EQ(error(ok), "");
  nn::Checkpoint not_json = ok;
  not_json.config = config.substr(0, config.size() / 2);
  EXPECT_EQ(error(not_json).rfind("m.bin: the stored model config is not valid JSON", 0), 0u) << error(not_json);
  nn::Checkpoint missing = ok;
  const std::string dropped = missing.params.back().name;
  missing.params.pop_back();
  const std::string e = error(missing);
  EXPECT_EQ(e.rfind("m.bin: ", 0), 0u) << e;
  EXPECT_NE(e.find(dropped), std::string::npos) << e;
}

// Loading skips the kernel disposition (KernelInit::kForRestore) and still holds every saved
// tensor bit for bit: the kernel points come from the file, not from a new draw.
TEST(ModelIo, LoadRestoresEveryTensorWithoutDrawingKernelPoints) {
  const std::string path = test::temp_path("load_state.bin");
  const CotregModel model = cotreg_model_make(test::tiny_cotreg_config());
  ASSERT_GT(model.backbone.unit_kernel.rows(), 0);
  cotreg_model_save(path, model);
  const CotregModel loaded = cotreg_model_load(path);
  std::remove(path.c_str());
  EXPECT_EQ(loaded.backbone.unit_kernel.rows(), 0);
  const nn::NamedParams sa = cotreg_model_state(model), sb = cotreg_model_state(loaded);
  ASSERT_EQ(sa.size(), sb.size());
  int buffers = 0;
  for (size_t k = 0; k < sa.size(); ++k) {
    EXPECT_EQ(sa.names[k], sb.names[k]);
    ASSERT_EQ(sa.tensors[k].numel(), sb.tensors[k].numel());
    EXPECT_EQ(0, std::memcmp(sa.tensors[k].data(), sb.tensors[k].data(), sizeof(float) * sa.tensors[k].numel())) << sa.names[k];
    buffers += sa.names[k].rfind("buffer.", 0) == 0;
  }
  EXPECT_GT(buffers, 0);  // the kernel points are among the compared tensors
  // A model made for restoring differs from the saved one until the checkpoint fills it.
  const CotregModel blank = cotreg_model_make(test::tiny_cotreg_config(), KernelInit::kForRestore);
  const nn::NamedParams sc = cotreg_model_state(blank);
  bool differs = false;
  for (size_t k = 0; k < sa.size(); ++k)
    if (sa.names[k].rfind("buffer.", 0) == 0)
      differs |= std::memcmp(sa.tensors[k].data(), sc.tensors[k].data(), sizeof(float) * sa.tensors[k].numel()) != 0;
  EXPECT_TRUE(differs);
}

// retune writes a new file: --out onto its input (by any name) is refused before the model is
// read, and the input keeps its bytes.
TEST(ModelIo, RetuneRefusesToWriteOverItsInput) {
  const std::string in = test::temp_path("retune_self.bin");
  cotreg_model_save(in, cotreg_model_make(test::tiny_cotreg_config()));
  const std::string bytes = io_read_file(in);
  const std::string error = test::error_message([&] { cotreg_model_retune(in, nullptr, in, "plane"); });
  EXPECT_EQ(error.rfind("retune --out " + in + ": is the input model (" + in + ")", 0), 0u) << error;
  EXPECT_EQ(io_read_file(in), bytes);
  std::remove(in.c_str());
}

// The CLI's default rotation search travels in the model file: absent from a plain model's config
// (so older files load and save unchanged), stored by retune, kept by a later OT-only retune, and
// an unknown name is refused without writing the output.
TEST(ModelIo, RetuneStoresTheDefaultRotationSearch) {
  const std::string in = test::temp_path("retune_rs_in.bin"), out = test::temp_path("retune_rs_out.bin"),
                    out2 = test::temp_path("retune_rs_out2.bin");
  cotreg_model_save(in, cotreg_model_make(test::tiny_cotreg_config()));
  EXPECT_EQ(cotreg_model_load(in).config.rotation_search, "none");
  EXPECT_FALSE(cotreg_config_to_json(cotreg_model_load(in).config).contains("rotation_search"));
  cotreg_model_retune(in, nullptr, out, "plane");
  const CotregModel b = cotreg_model_load(out);
  EXPECT_EQ(b.config.rotation_search, "plane");
  EXPECT_EQ(b.config.coarse_ot.tau, cotreg_model_load(in).config.coarse_ot.tau);
  cotreg_model_retune(out, nlohmann::json::parse(R"({"coarse_ot": {"tau": 0.05}})"), out2);
  EXPECT_EQ(cotreg_model_load(out2).config.rotation_search, "plane");
  EXPECT_EQ(cotreg_model_load(out2).config.coarse_ot.tau, 0.05);
  std::remove(out.c_str());
  const std::string msg =
      test::error_message([&] { cotreg_model_retune(in, nullptr, out, "spin"); });
  EXPECT_NE(msg.find("rotation_search"), std::string::npos) << msg;
  EXPECT_NE(msg.find(in), std::string::npos) << msg;
  EXPECT_THROW(cotreg_model_load(out), Error);
  for (const auto& p : {in, out2}) std::remove(p.c_str());
}

}  // namespace
}  // namespace cotreg
