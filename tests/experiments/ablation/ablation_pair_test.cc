#include "experiments/ablation/ablation_pair.h"

#include <gtest/gtest.h>

#include <string>

#include "common/check.h"
#include "tests/pipeline/model/tiny_config.h"

namespace cotreg {
namespace {

// An untrained model on the 15 cm grid: its matches are poor, so RANSAC's pose depends on its
// samples, which is what --seed must reach.
TEST(AblationPair, TheSeedReachesRansac) {
  CotregConfig c = test::tiny_cotreg_config();
  c.seed = 3;
  const CotregModel model = cotreg_model_make(c);
  const Dataset ds = dataset_open(std::string(COTREG_DATA_DIR) + "/3dmatch");
  const PairEntry& e = ds.pairs.at(0);
  const nlohmann::json a = ablation_evaluate_pair(model, e, ds, 250, 0);
  const nlohmann::json b = ablation_evaluate_pair(model, e, ds, 250, 0);
  const nlohmann::json other = ablation_evaluate_pair(model, e, ds, 250, 5);
  ASSERT_TRUE(a["ok"].get<bool>()) << a.dump();
  EXPECT_EQ(a["correspondences"].get<int>(), 250);
  EXPECT_TRUE(a["has_info"].get<bool>());  // pair 0 of the folder has a gt.info record
  EXPECT_EQ(a["rre_deg"], b["rre_deg"]);   // deterministic for one seed
  EXPECT_NE(a["rre_deg"], other["rre_deg"]);
  EXPECT_EQ(a["inlier_ratio"], other["inlier_ratio"]);  // the matches do not depend on it
}

// Each row runs with its own OS and SM switches; a model whose PE is not the row's is refused,
// naming its file.
TEST(AblationPair, RowSwitchesReachTheModelAndAMismatchedPeIsRefused) {
  const CotregModel made = cotreg_model_make(test::tiny_cotreg_config());
  for (const bool os : {false, true})
    for (const bool sm : {false, true}) {
      CotregModel m = made;
      AblationRowSpec row;
      row.model_path = "m.bin";
      row.pe = made.config.positional_encoding;
      row.os = os;
      row.sm = sm;
      ablation_apply_switches(row, &m);
      EXPECT_EQ(m.config.overlap_marginals, os);
      EXPECT_EQ(m.config.structural_matching, sm);
      row.pe = !row.pe;
      try {
        ablation_apply_switches(row, &m);
        ADD_FAILURE() << "a model with the other PE was accepted";
      } catch (const Error& e) {
        EXPECT_NE(std::string(e.what()).find("m.bin: positional_encoding"), std::string::npos)
            << e.what();
      }
    }
}

}  // namespace
}  // namespace cotreg
