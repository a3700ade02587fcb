#include "pipeline/model/config_json.h"

#include <gtest/gtest.h>

#include "common/check.h"
#include "tests/error_message.h"

namespace cotreg {
namespace {

TEST(ConfigJson, RoundTripsEveryField) {
  CotregConfig c = CotregConfig::cpu_small();
  c.coarse_ot.eps = 0.02;
  c.fine_ot.n_inner = 37;
  c.patch_k = 24;
  c.rotation_search = "o24";
  c.coarse_circle.log_scale = 17;
  c.fine_circle.log_scale = 19;
  c.structural_matching = false;  // the ablation switches and the OT weights off their defaults
  c.overlap_marginals = false;
  c.positional_encoding = false;
  c.coarse_ot.xi2 = 0.7;
  c.fine_ot.xi1 = 0.9;
  const CotregConfig d = cotreg_config_from_json(cotreg_config_to_json(c), "test");
  EXPECT_EQ(cotreg_config_to_json(d), cotreg_config_to_json(c));
  EXPECT_EQ(d.coarse_ot.eps, 0.02);
  EXPECT_EQ(d.fine_ot.n_inner, 37);
  EXPECT_EQ(d.rotation_search, "o24");
  EXPECT_EQ(d.coarse_circle.log_scale, 17);
  EXPECT_EQ(d.fine_circle.log_scale, 19);
  EXPECT_FALSE(d.structural_matching);
  EXPECT_FALSE(d.overlap_marginals);
  EXPECT_FALSE(d.positional_encoding);
  EXPECT_EQ(d.coarse_ot.xi2, 0.7);
  EXPECT_EQ(d.fine_ot.xi1, 0.9);
}

// A config that changes num_stages without neighbor_limits repeats the preset's last limit.
TEST(ConfigJson, MoreStagesWithoutNeighborLimitsRepeatTheLastLimit) {
  const CotregConfig preset = CotregConfig::cpu_small();
  const int stages = preset.backbone.pyramid.num_stages;
  const CotregConfig c = cotreg_config_from_json(
      nlohmann::json{{"preset", "cpu-small"}, {"num_stages", stages + 1}}, "stages.json");
  ASSERT_EQ(c.backbone.pyramid.neighbor_limits.size(), static_cast<size_t>(stages + 1));
  for (int k = 0; k < stages; ++k)
    EXPECT_EQ(c.backbone.pyramid.neighbor_limits[k], preset.backbone.pyramid.neighbor_limits[k]);
  EXPECT_EQ(c.backbone.pyramid.neighbor_limits[stages], preset.backbone.pyramid.neighbor_limits.back());
}

TEST(ConfigJson, RejectsAnUnknownRotationSearchNamingTheFile) {
  const std::string msg = test::error_message([&] {
    cotreg_config_from_json(
        nlohmann::json::parse(R"({"preset": "cpu-small", "rotation_search": "planes"})"), "m.json");
  });
  EXPECT_NE(msg.find("m.json"), std::string::npos) << msg;
  EXPECT_NE(msg.find("planes"), std::string::npos) << msg;
}

TEST(ConfigJson, IntegerFieldsTakeOnlyIntegersInTheirRange) {
  const auto fails = [](const std::string& body, const char* needle) {
    try {
      cotreg_config_from_json(nlohmann::json::parse(R"({"preset": "cpu-small", )" + body + "}"), "m.json");
      ADD_FAILURE() << "accepted " << body;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  fails(R"("patch_k": 31.5)", "key 'patch_k' must be an integer (got 31.5)");  // was truncated to 31
  fails(R"("patch_k": 1e300)", "key 'patch_k' must be an integer");            // was undefined behaviour
  fails(R"("patch_k": 4294967296)", "key 'patch_k' is out of range");           // does not fit int
  fails(R"("seed": -1)", "key 'seed' is out of range: -1 not in [0, ");         // seed is unsigned
  fails(R"("neighbor_limits": [38, 36.5, 36, 38])", "key 'neighbor_limits[1]' must be an integer");
  fails(R"("coarse_ot": {"n_inner": 2.5})", "key 'coarse_ot.n_inner' must be an integer");
  fails(R"("n_outer_typo": 1)", "unknown key");
  fails(R"("coarse_ot": 3)", "'coarse_ot' must be a JSON object (got 3)");
  // Integers and integer-valued doubles where a double is wanted still read.
  const CotregConfig c = cotreg_config_from_json(
      nlohmann::json::parse(R"({"preset": "cpu-small", "patch_k": 24, "seed": 18446744073709551615, "lambda": 1})"), "m.json");
  EXPECT_EQ(c.patch_k, 24);
  EXPECT_EQ(c.seed, 18446744073709551615ull);
  EXPECT_EQ(c.lambda, 1.0);
}

TEST(ConfigJson, OtOverrideChangesOnlyTheSolvers) {
  CotregConfig c = CotregConfig::cpu_small();
  const nlohmann::json before = cotreg_config_to_json(c);
  cotreg_config_override_ot(
      c, nlohmann::json::parse(R"({"coarse_ot": {"eps": 0.01, "n_inner": 1000, "inner_tol": 1e-6}, "fine_ot": {"xi2": 0}})"),
      "--ot-override");
  EXPECT_EQ(c.coarse_ot.eps, 0.01);
  EXPECT_EQ(c.coarse_ot.n_inner, 1000);
  EXPECT_EQ(c.coarse_ot.inner_tol, 1e-6);
  EXPECT_EQ(c.coarse_ot.tau, CotregConfig::cpu_small().coarse_ot.tau);  // untouched keys stay
  EXPECT_EQ(c.fine_ot.xi2, 0.0);
  nlohmann::json after = cotreg_config_to_json(c);
  after["coarse_ot"] = before["coarse_ot"];
  after["fine_ot"] = before["fine_ot"];
  EXPECT_EQ(after, before);  // nothing outside the two solvers moved
  // The marginals switch is inference-only too.
  cotreg_config_override_ot(c, nlohmann::json::parse(R"({"overlap_marginals": false})"), "--ot-override");
  EXPECT_FALSE(c.overlap_marginals);
  EXPECT_EQ(c.coarse_ot.eps, 0.01);
}

TEST(ConfigJson, OtOverrideRejectsArchitectureKeysAndBadValues) {
  CotregConfig c = CotregConfig::cpu_small();
  const auto fails = [&](const char* text, const char* needle) {
    try {
      cotreg_config_override_ot(c, nlohmann::json::parse(text), "--ot-override");
      ADD_FAILURE() << "accepted " << text;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  fails(R"({"patch_k": 8})", "patch_k");                       // would not fit the weights
  fails(R"({"coarse_ot": {"epsilon": 0.1}})", "coarse_ot.epsilon");
  fails(R"({"coarse_ot": {"eps": "big"}})", "coarse_ot.eps");
  fails(R"({"coarse_ot": {"eps": -1}})", "--ot-override");
  fails(R"({"fine_ot": {"tau": 0}})", "fine_ot: CoupledOtOptions: tau");
  // a refused override leaves the config as it was (each case above started from the preset)
  EXPECT_EQ(cotreg_config_to_json(c), cotreg_config_to_json(CotregConfig::cpu_small()));
  // inner_tol is for inference only: a model or training config may not carry it.
  EXPECT_THROW(cotreg_config_from_json(nlohmann::json::parse(R"({"preset": "cpu-small", "coarse_ot": {"inner_tol": 1e-6}})"), "cfg"),
               Error);
}

}  // namespace
}  // namespace cotreg
