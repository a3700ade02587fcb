#include "pipeline/train/trainer.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>

#include "common/check.h"
#include "nn/checkpoint.h"
#include "pipeline/geometry/transform.h"
#include "pipeline/io/cloud_io.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/pairs.h"
#include "pipeline/io/ply.h"
#include "pipeline/model/model_io.h"
#include "tests/error_message.h"
#include "tests/omp_threads.h"
#include "tests/pipeline/test_util.h"
#include "tests/temp_dir.h"

namespace cotreg {
namespace {

namespace fs = std::filesystem;

// Small enough for a test: 15 cm points, 3 stages, two real scans cropped on the fly.
TrainConfig tiny_train_config() {
  TrainConfig c;
  c.model = CotregConfig::cpu_small();
  c.model.backbone.first_feats = 16;
  c.model.backbone.bottleneck = 32;
  c.model.backbone.pyramid.num_stages = 3;
  c.model.backbone.pyramid.neighbor_limits = {24, 24, 24};
  c.model.backbone.pyramid.first_voxel = 0.15;
  c.model.overlap_radius = c.model.pos_radius = 0.2;
  c.model.neg_radius = 0.6;
  c.model.patch_k = 16;
  c.model.train_coarse_samples = 8;
  c.data_dir = COTREG_DATA_DIR;
  c.scans = {"single_scans_unposed/scannet_scene0000_00_recon.ply", "single_scans_unposed/sunrgbd_000017_view.ply"};
  c.crops_per_scan = 1;
  c.crop.voxel = 0.15;
  c.crop.overlap_radius = 0.2;
  c.epochs = 3;
  c.max_points = 1500;
  c.lr = 1e-3;
  return c;
}

std::string temp_dir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("cotreg_trainer_test_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  return p.string();
}

// A fresh run of `steps` optimiser steps into temp_dir(name), no progress line.
TrainResult train_steps(const TrainConfig& c, const std::string& name, int64_t steps) {
  TrainRunOptions o;
  o.out_dir = temp_dir(name);
  o.max_steps = steps;
  o.progress = false;
  return train_run(c, o);
}

// A killed run: `kill_at` steps into o.out_dir, then --resume to `total`; o comes back as resumed.
TrainResult train_killed_and_resumed(const TrainConfig& c, TrainRunOptions& o, int64_t kill_at, int64_t total) {
  o.resume = false;
  o.max_steps = kill_at;
  train_run(c, o);
  o.resume = true;
  o.max_steps = total;
  return train_run(c, o);
}

TEST(Trainer, ConfigJsonRoundTripAndErrors) {
  const TrainConfig c = tiny_train_config();
  const nlohmann::json j = train_config_to_json(c);
  const TrainConfig back = train_config_from_json(j, "mem.json");
  EXPECT_EQ(train_config_to_json(back).dump(), j.dump());
  nlohmann::json bad = j;
  bad["learning_rate"] = 1;
  const std::string msg = test::error_message([&] { train_config_from_json(bad, "typo.json"); });
  EXPECT_NE(msg.find("learning_rate"), std::string::npos) << msg;
  EXPECT_NE(msg.find("typo.json"), std::string::npos) << msg;
  bad = j;
  bad["lr"] = -1;
  EXPECT_THROW(train_config_from_json(bad, "neg.json"), Error);
  bad = j;
  bad["datasets"] = {"3dmatch"};
  EXPECT_THROW(train_config_from_json(bad, "val.json"), Error);
  bad = j;
  bad["model"]["preset"] = "huge";
  EXPECT_THROW(train_config_from_json(bad, "preset.json"), Error);
  // Nested keys are named with their object; integers are not truncated.
  const auto message = [](const nlohmann::json& k) {
    return test::error_message([&] { train_config_from_json(k, "k.json"); });
  };
  bad = j;
  bad["crop"] = {{"overlap_min", "x"}};
  EXPECT_NE(message(bad).find("key 'crop.overlap_min' has the wrong type"), std::string::npos) << message(bad);
  bad = j;
  bad["crop"] = 3;
  EXPECT_NE(message(bad).find("'crop' must be a JSON object"), std::string::npos) << message(bad);
  bad = j;
  bad["epochs"] = 0.5;
  EXPECT_NE(message(bad).find("key 'epochs' must be an integer (got 0.5)"), std::string::npos) << message(bad);
  bad = j;
  bad["validation"] = {{"every_epochs", -1e300}};
  EXPECT_NE(message(bad).find("key 'validation.every_epochs' must be an integer"), std::string::npos) << message(bad);
  // crop.split: "any" (the default) or "horizontal", which round-trips; anything else is named.
  nlohmann::json split = j;
  split["crop"]["split"] = "horizontal";
  const TrainConfig h = train_config_from_json(split, "split.json");
  EXPECT_EQ(h.crop.split, CropSplit::kHorizontal);
  EXPECT_EQ(train_config_to_json(h)["crop"]["split"], "horizontal");
  split["crop"].erase("split");
  EXPECT_EQ(train_config_from_json(split, "split.json").crop.split, CropSplit::kAnyDirection);
  split["crop"]["split"] = "vertical";
  EXPECT_NE(message(split).find("crop.split must be \"any\" or \"horizontal\", got \"vertical\""), std::string::npos)
      << message(split);
  // A config file that is not JSON is named.
  const std::string file = temp_dir("notjson") + ".json";
  io_write_file_atomic(file, "{\"lr\": 5e-4,");
  const std::string e = test::error_message([&] { train_config_read(file); });
  EXPECT_NE(e.find(file + ": not valid JSON"), std::string::npos) << e;
  fs::remove(file);
}

TEST(Trainer, APosedCloudBeyondTheVoxelGridIsNamed) {
  const test::TempDir dir("trainer_far");
  PointCloud ok, far;
  ok.points = PointsF::Random(50, 3);
  far.points = ok.points;
  far.points(4, 1) = 1e33f;  // readable (finite), but no voxel grid holds it
  ply_write(dir.file("ok.ply"), ok);
  ply_write(dir.file("far.ply"), far);
  TrainItem item;
  item.source = dir.file("ok.ply");
  item.target = dir.file("far.ply");
  const std::string msg =
      test::error_message([&] { train_sample_make(tiny_train_config(), item, 0); });
  EXPECT_EQ(msg.rfind(dir.file("far.ply") + ": voxel_subsample", 0), 0u) << msg;
}

// augment_noise on a posed pair (the shipped recipes use 2.5 mm): after voxelising, each cloud
// gets its own Gaussian noise of that sigma, clamped at 3 sigma, and the ground truth is untouched.
TEST(Trainer, PosedPairNoiseHasItsSigmaPerCloudAndLeavesTheGroundTruth) {
  const test::TempDir dir("trainer_noise");
  PointCloud cloud;
  cloud.points = PointsF::Random(3000, 3) * 2.0f;
  ply_write(dir.file("a.ply"), cloud);
  TrainItem item;
  item.source = item.target = dir.file("a.ply");
  item.T(0, 3) = 0.5;
  TrainConfig c = tiny_train_config();
  c.augment_rotation_deg = 0;
  c.max_points = 0;
  const TrainSample plain = train_sample_make(c, item, 0);
  c.augment_noise = 0.01;
  const TrainSample noisy = train_sample_make(c, item, 0);
  ASSERT_EQ(noisy.source.rows(), plain.source.rows());
  ASSERT_GT(plain.source.rows(), 500);
  EXPECT_TRUE(noisy.T == plain.T);
  for (const auto& [a, b] : {std::pair{&plain.source, &noisy.source}, std::pair{&plain.target, &noisy.target}}) {
    const Eigen::ArrayXXf d = (*b - *a).array();
    EXPECT_LE(d.abs().maxCoeff(), 3 * 0.01 + 1e-6);
    const double rms = std::sqrt(d.square().mean());
    EXPECT_NEAR(rms, 0.01, 0.0005);  // a clamped normal's RMS is 0.986 sigma; 3 x 1000s of draws
    EXPECT_NEAR(d.mean(), 0.0, 0.0005);
  }
  EXPECT_FALSE((noisy.source - plain.source).isApprox(noisy.target - plain.target));  // independent draws
}

TEST(Trainer, SamplesAreDeterministicPerEpoch) {
  const TrainConfig c = tiny_train_config();
  const std::vector<TrainItem> items = train_items(c);
  ASSERT_EQ(items.size(), 2u);
  const TrainSample a = train_sample_make(c, items[0], 0), b = train_sample_make(c, items[0], 0);
  const TrainSample e1 = train_sample_make(c, items[0], 1);
  EXPECT_TRUE(a.source == b.source);
  EXPECT_TRUE(a.T == b.T);
  EXPECT_FALSE(a.T == e1.T);
  EXPECT_LE(a.source.rows(), 1500);
}

// Each epoch's order is a Fisher-Yates shuffle seeded by the epoch: over 600 epochs every one
// of the 6 orders of 3 items comes up about 100 times (a shuffle that swaps only with earlier
// slots, Sattolo's, would give the 2 cyclic ones only), an epoch repeats its own order, and
// max_pairs_per_epoch takes its first entries.
TEST(Trainer, EpochOrderIsAUniformShuffleSeededByTheEpoch) {
  const TrainConfig c = tiny_train_config();
  std::map<std::vector<int64_t>, int> seen;
  for (int64_t epoch = 0; epoch < 600; ++epoch) ++seen[train_epoch_order(c, 3, epoch, 3)];
  ASSERT_EQ(seen.size(), 6u);
  for (const auto& [order, n] : seen) {
    EXPECT_GT(n, 60) << order[0] << order[1] << order[2];
    EXPECT_LT(n, 140) << order[0] << order[1] << order[2];
  }
  const std::vector<int64_t> full = train_epoch_order(c, 10, 4, 10);
  EXPECT_EQ(train_epoch_order(c, 10, 4, 10), full);
  EXPECT_NE(train_epoch_order(c, 10, 5, 10), full);
  EXPECT_EQ(train_epoch_order(c, 10, 4, 3), std::vector<int64_t>(full.begin(), full.begin() + 3));
  EXPECT_THROW(train_epoch_order(c, 3, 0, 4), Error);
}

// augment_crops rotates a crop pair's source after the crop is made: the target and the points'
// order are unchanged, and the updated ground truth maps the rotated source exactly where the
// original ground truth maps the unrotated one. Off (the default), a crop pair ignores
// augment_rotation_deg, as every config before it trained.
TEST(Trainer, AugmentCropsRotatesTheCropSourceAndKeepsItsGroundTruthConsistent) {
  TrainConfig off = tiny_train_config();
  off.augment_rotation_deg = 180;
  TrainConfig on = off;
  on.augment_crops = true;
  const std::vector<TrainItem> items = train_items(off);
  const TrainSample a = train_sample_make(off, items[0], 0), b = train_sample_make(on, items[0], 0);
  off.augment_rotation_deg = 0;
  EXPECT_TRUE(train_sample_make(off, items[0], 0).T == a.T) << "off: the rotation must not touch crop pairs";
  ASSERT_TRUE(a.target == b.target);
  ASSERT_EQ(a.source.rows(), b.source.rows());
  const PointsF mapped_a = transform_points(a.T, a.source), mapped_b = transform_points(b.T, b.source);
  EXPECT_LT((mapped_a - mapped_b).cwiseAbs().maxCoeff(), 1e-4f);  // float32 points of a ~5 m scan
  EXPECT_GT((a.source - b.source).cwiseAbs().maxCoeff(), 0.05f);   // and the source did move
  // The key round-trips, and is written only when on (older run configs stay byte-identical).
  EXPECT_FALSE(train_config_to_json(off).contains("augment_crops"));
  EXPECT_TRUE(train_config_from_json(train_config_to_json(on), "on.json").augment_crops);
}

// A source's scale multiplies its clouds and its ground-truth translation: a posed pair stays
// consistent (the scaled GT maps the scaled source onto the scaled target as the original GT
// does at 1:1), a crop pair is cut from the scaled scan, and bad entries are named.
TEST(Trainer, ScalesMultiplyASourcesCloudsAndGroundTruthTranslation) {
  TrainConfig one = tiny_train_config();
  one.scans.clear();
  one.datasets = {"bunny"};
  one.model.backbone.pyramid.first_voxel = 0.004;  // a 15 cm bunny at 1:1
  one.augment_rotation_deg = 0;
  one.max_points = 0;
  TrainConfig ten = one;
  ten.scales["bunny"] = 10;
  ten.model.backbone.pyramid.first_voxel = 0.04;  // the same grid relative to the scan
  const std::vector<TrainItem> items1 = train_items(one), items10 = train_items(ten);
  ASSERT_EQ(items10.size(), 3u);
  EXPECT_EQ(items1[0].scale, 1.0);
  EXPECT_EQ(items10[0].scale, 10.0);
  EXPECT_EQ(train_items_summary(ten, items10), "training items: 3\n  bunny: 3 posed pairs, scale 10\n");
  const TrainSample a = train_sample_make(one, items1[0], 0), b = train_sample_make(ten, items10[0], 0);
  // The same grid relative to the scan, up to float rounding at cell borders: nearly the same
  // points, 10x as far out, and the scaled GT maps them 10x as far.
  EXPECT_NEAR(double(b.source.rows()) / a.source.rows(), 1.0, 0.01);
  const auto centroid = [](const PointsF& p) { return Eigen::Vector3d(p.cast<double>().colwise().mean()); };
  EXPECT_LT((centroid(b.source) - 10 * centroid(a.source)).norm(), 1e-3);  // 1 mm of a 1.5 m bunny
  EXPECT_LT((centroid(transform_points(b.T, b.source)) - 10 * centroid(transform_points(a.T, a.source))).norm(), 1e-3);
  const Eigen::Matrix3d Ra = a.T.topLeftCorner(3, 3), Rb = b.T.topLeftCorner(3, 3);
  const Eigen::Vector3d ta = a.T.topRightCorner(3, 1), tb = b.T.topRightCorner(3, 1);
  EXPECT_TRUE(Ra == Rb);
  EXPECT_LT((tb - 10 * ta).norm(), 1e-12);
  EXPECT_GT(ta.norm(), 0.01);  // the bunny pair does translate
  // Crops of a scaled scan have the scaled extent.
  TrainConfig crops = tiny_train_config();
  crops.scans.resize(1);
  TrainConfig crops_half = crops;
  crops_half.scales[crops.scans[0]] = 0.5;
  const TrainSample c1 = train_sample_make(crops, train_items(crops)[0], 0);
  const TrainSample c2 = train_sample_make(crops_half, train_items(crops_half)[0], 0);
  const auto extent = [](const PointsF& p) { return (p.colwise().maxCoeff() - p.colwise().minCoeff()).maxCoeff(); };
  EXPECT_NEAR(extent(c2.target) / extent(c1.target), 0.5, 0.1);
  // The key round-trips and is written only when set.
  EXPECT_FALSE(train_config_to_json(one).contains("scales"));
  EXPECT_EQ(train_config_from_json(train_config_to_json(ten), "ten.json").scales.at("bunny"), 10.0);
  nlohmann::json bad = train_config_to_json(ten);
  bad["scales"] = {{"kitti", 0.1}};  // not an entry of datasets, pair_lists or scans
  const std::string msg = test::error_message([&] { train_config_from_json(bad, "scales.json"); });
  EXPECT_NE(msg.find("kitti"), std::string::npos) << msg;
  bad["scales"] = {{"bunny", -1}};
  EXPECT_THROW(train_config_from_json(bad, "neg.json"), Error);
  bad["scales"] = {{"bunny", "ten"}};
  EXPECT_THROW(train_config_from_json(bad, "str.json"), Error);
}

// A posed pair far from its files' origin (the bunny moved 2 km away, in double) trains about
// its clouds' own origins: the sample's clouds are local (within the bunny's extent of 0) and
// its pose is the files' pose converted in, so it maps the source onto the target as the near
// pair's does. A far scan's crops are local too. Both were refused before (float32 would round
// them at 2.4e-4 m, beyond 128 x the bunny's 15 cm).
TEST(Trainer, FarCloudsTrainAboutTheirOwnOrigins) {
  const test::TempDir dir("trainer_far_pair");
  const std::string bunny = std::string(COTREG_DATA_DIR) + "/bunny";
  const Eigen::Vector3d offset(1234.5, -2000.25, 300.125);
  test::write_moved_double_ply(bunny + "/bun000.ply", dir.file("a.ply"), offset);
  test::write_moved_double_ply(bunny + "/bun045.ply", dir.file("b.ply"), offset);
  TrainConfig near = tiny_train_config();
  near.scans.clear();
  near.datasets = {"bunny"};
  near.model.backbone.pyramid.first_voxel = 0.004;
  near.augment_rotation_deg = 0;
  near.max_points = 0;
  const std::vector<TrainItem> near_items = train_items(near);
  const TrainItem* item = nullptr;
  for (const TrainItem& it : near_items)
    if (it.source.find("bun045") != std::string::npos &&
        it.target.find("bun000") != std::string::npos)
      item = &it;
  ASSERT_NE(item, nullptr);
  TrainItem far_item = *item;
  far_item.source = dir.file("b.ply");
  far_item.target = dir.file("a.ply");
  far_item.T = transform_from_local(item->T, offset, offset);  // the files' pose of the moved pair
  const TrainSample a = train_sample_make(near, *item, 0), b = train_sample_make(near, far_item, 0);
  const LocalCloud src = cloud_read_local(far_item.source), tgt = cloud_read_local(far_item.target);
  ASSERT_FALSE(src.origin.isZero(0));
  EXPECT_TRUE(b.T == transform_to_local(far_item.T, src.origin, tgt.origin));
  EXPECT_LT(b.source.cwiseAbs().maxCoeff(), 0.2f);
  EXPECT_NEAR(double(b.source.rows()) / a.source.rows(), 1.0, 0.05);  // another grid anchor
  // The share of source points within 5 mm of the target under each sample's pose.
  auto aligned = [](const TrainSample& s) {
    const PointsF moved = transform_points(s.T, s.source);
    int hits = 0;
    for (Eigen::Index i = 0; i < moved.rows(); ++i)
      hits += (s.target.rowwise() - moved.row(i)).rowwise().squaredNorm().minCoeff() < 25e-6f;
    return double(hits) / moved.rows();
  };
  EXPECT_GT(aligned(a), 0.3);
  EXPECT_NEAR(aligned(b), aligned(a), 0.05);
  // A far scan's crops: local clouds.
  TrainConfig crops = tiny_train_config();
  crops.model.backbone.pyramid.first_voxel = crops.crop.voxel = 0.004;
  crops.crop.overlap_radius = 0.006;
  crops.data_dir = dir.path;
  crops.scans = {"a.ply"};
  const TrainSample c = train_sample_make(crops, train_items(crops)[0], 0);
  EXPECT_GT(c.source.rows(), 100);
  EXPECT_LT(c.target.cwiseAbs().maxCoeff(), 1.0f);
}

// scan_crops overrides crops_per_scan for the scans it names, and only names scans.
TEST(Trainer, ScanCropsSetsThatScansCropCount) {
  TrainConfig c = tiny_train_config();
  c.crops_per_scan = 3;
  c.scan_crops[c.scans[1]] = 5;
  const std::vector<TrainItem> items = train_items(c);
  ASSERT_EQ(items.size(), 8u);
  EXPECT_EQ(items[2].scan, items[0].scan);
  EXPECT_NE(items[3].scan, items[0].scan);
  EXPECT_EQ(items[7].crop_index, 4);
  EXPECT_EQ(train_config_from_json(train_config_to_json(c), "c.json").scan_crops.at(c.scans[1]), 5);
  c.scales[c.scans[1]] = 0.5;
  c.max_pairs_per_epoch = 4;
  EXPECT_EQ(train_items_summary(c, train_items(c)),
            "training items: 8 (a seeded 4 of them per epoch)\n"
            "  " + c.scans[0] + ": 3 crops per epoch\n"
            "  " + c.scans[1] + ": 5 crops per epoch, scale 0.5\n");
  EXPECT_FALSE(train_config_to_json(tiny_train_config()).contains("scan_crops"));
  nlohmann::json bad = train_config_to_json(c);
  bad["scan_crops"] = {{"bunny", 2}};
  EXPECT_THROW(train_config_from_json(bad, "name.json"), Error);
  bad["scan_crops"] = {{c.scans[1], 0}};
  EXPECT_THROW(train_config_from_json(bad, "zero.json"), Error);
}

// Every config in configs/ parses, validates and resolves to existing training data.
// The 3DMatch validation fragments are refused however they are named: as a pair of a pair list,
// through a doubled slash or a symlinked folder, and as a scan to crop (which the name check
// before this test did not look at).
TEST(Trainer, NeverTrainsOnAValidationFragment) {
  const std::string data = COTREG_DATA_DIR;
  const std::string scan = data + "/single_scans_unposed/sunrgbd_000017_view.ply";
  const std::string frag = "7-scenes-redkitchen/cloud_bin_0.ds025.ply";
  const test::TempDir tmp("fragments");
  const std::string dir = tmp.path;
  fs::create_directory_symlink(data + "/3dmatch/fragments", dir + "/linked");
  const std::string I = " 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n";
  const auto items_of_list = [&](const std::string& source) {
    const std::string list = dir + "/pairs.txt";
    io_write_file_atomic(list, source + " " + scan + I);
    TrainConfig c = tiny_train_config();
    c.scans.clear();
    c.pair_lists = {list};
    return train_items(c);
  };
  const auto refused = [](const auto& f, const std::string& what) {
    try {
      f();
      ADD_FAILURE() << what << ": accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("validation fragment; it must not be trained on"), std::string::npos)
          << what << ": " << e.what();
    }
  };
  ASSERT_EQ(items_of_list(scan).size(), 1u);  // a pair list of real clouds trains
  refused([&] { items_of_list(data + "/3dmatch/fragments/" + frag); }, "plain path");
  refused([&] { items_of_list(data + "/3dmatch//fragments/" + frag); }, "doubled slash");
  refused([&] { items_of_list(dir + "/linked/" + frag); }, "symlinked folder");
  refused(
      [&] {
        TrainConfig c = tiny_train_config();
        c.scans.push_back(data + "/3dmatch/fragments/" + frag);
        train_items(c);
      },
      "a scan to crop");
}

// A run that diverges stops with an error naming the step, the pair and the step the checkpoint
// holds, and that checkpoint (written before the bad step) still loads. Before, the first loss
// check to see a NaN threw alone ("circle_loss: non-finite distance at (0, 0)").
TEST(Trainer, ADivergingRunStopsAtTheFirstNonFiniteStepAndKeepsItsLastCheckpoint) {
  TrainConfig c = tiny_train_config();
  c.lr = 1e30;  // valid, and the first Adam step sends the weights to ~1e30
  c.clip_norm = 0;
  c.checkpoint_every = 1;
  TrainRunOptions o;
  o.out_dir = temp_dir("diverge");
  o.max_steps = 4;
  o.progress = false;
  std::string msg;
  try {
    train_run(c, o);
  } catch (const Error& e) {
    msg = e.what();
  }
  ASSERT_FALSE(msg.empty()) << "a run at lr 1e30 finished";
  // e.g. "train: step 1 (OUT/checkpoint.bin holds step 1): sunrgbd_000017_view.ply#crop0:
  // circle_loss: non-finite distance at (0, 0) [...]"
  EXPECT_EQ(msg.rfind("train: step ", 0), 0u) << msg;
  EXPECT_NE(msg.find("#crop"), std::string::npos) << msg;
  const nn::Checkpoint ck = nn::checkpoint_load(o.out_dir + "/checkpoint.bin");
  EXPECT_GE(ck.step, 1);
  EXPECT_LT(ck.step, 4);
  EXPECT_NE(msg.find("train: step " + std::to_string(ck.step) + " (" + o.out_dir + "/checkpoint.bin holds step " +
                     std::to_string(ck.step) + "): "),
            std::string::npos)
      << msg;
  fs::remove_all(o.out_dir);
}

TEST(Trainer, EveryShippedConfigParsesAndFindsItsData) {
  int n = 0;
  for (const auto& e : fs::directory_iterator(fs::path(COTREG_SOURCE_DIR) / "configs")) {
    if (e.path().extension() != ".json") continue;
    SCOPED_TRACE(e.path().string());
    TrainConfig c = train_config_read(e.path().string());
    c.data_dir = COTREG_DATA_DIR;
    const std::vector<TrainItem> items = train_items(c);
    EXPECT_GT(items.size(), 0u);
    ++n;
  }
  EXPECT_GE(n, 9);  // cpu-small and its 7 variants, 3dmatch
}

// Kill after 2 steps and resume: identical to 4 uninterrupted steps, bit for bit.
// A CSV without one column (by index), to compare logs but for their seconds column
// (train_log.csv: the 10th of 11, validation.csv: the 11th and last).
std::string csv_without_column(const std::string& csv, size_t drop) {
  std::string out;
  for (std::string_view line : io_split_lines(csv)) {
    size_t col = 0;
    for (std::string_view field : io_split_tokens(line, true))
      if (col++ != drop) out += std::string(field) + ",";
    out += "\n";
  }
  return out;
}
constexpr size_t kTrainLogSeconds = 9, kValidationSeconds = 10;

TEST(Trainer, ResumeIsBitIdenticalToAnUninterruptedRun) {
  const TrainConfig c = tiny_train_config();
  TrainRunOptions full;
  full.out_dir = temp_dir("full");
  full.max_steps = 4;
  full.progress = false;
  const TrainResult rf = train_run(c, full);
  ASSERT_EQ(rf.log.size(), 4u);

  TrainRunOptions part = full;
  part.out_dir = temp_dir("part");
  const TrainResult rr = train_killed_and_resumed(c, part, 2, 4);
  ASSERT_EQ(rr.log.size(), 2u);
  for (int k = 0; k < 2; ++k) EXPECT_EQ(rr.log[k].loss.total, rf.log[k + 2].loss.total) << "step " << k + 2;

  const nn::Checkpoint a = nn::checkpoint_load(rf.checkpoint), b = nn::checkpoint_load(rr.checkpoint);
  ASSERT_EQ(a.params.size(), b.params.size());
  for (size_t k = 0; k < a.params.size(); ++k) EXPECT_EQ(a.params[k].values, b.params[k].values) << a.params[k].name;
  EXPECT_EQ(a.optimizer_state.size(), b.optimizer_state.size());
  EXPECT_EQ(io_read_file(full.out_dir + "/train_log.csv").size() > 0, true);
  // The CSV of the resumed run holds all four steps once.
  const std::string csv = io_read_file(part.out_dir + "/train_log.csv");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 5);
  // Each row ends with its step's pair, as the log of the run has it.
  const std::string full_csv = io_read_file(full.out_dir + "/train_log.csv");
  const auto rows = io_split_lines(full_csv);
  ASSERT_GE(rows.size(), 5u);
  for (int k = 0; k < 4; ++k) {
    const std::string& pair = rf.log[k].pair;
    ASSERT_FALSE(pair.empty());
    ASSERT_GT(rows[k + 1].size(), pair.size());
    EXPECT_EQ(rows[k + 1].substr(rows[k + 1].size() - pair.size() - 1), "," + pair) << rows[k + 1];
  }

  // The model file rebuilds the network; a corrupted file is refused with its name.
  const CotregModel m = cotreg_model_load(rf.model_file);
  EXPECT_EQ(m.config.backbone.first_feats, 16);
  std::string bytes = io_read_file(rf.model_file);
  bytes[bytes.size() / 2] ^= 0x5a;
  const std::string broken = full.out_dir + "/broken.bin";
  io_write_file_atomic(broken, bytes);
  const std::string msg = test::error_message([&] { cotreg_model_load(broken); });
  EXPECT_NE(msg.find("broken.bin"), std::string::npos) << msg;
  // Resuming with a different config is refused.
  TrainConfig other = c;
  other.lr = 2e-3;
  EXPECT_THROW(train_run(other, part), Error);
  fs::remove_all(full.out_dir);
  fs::remove_all(part.out_dir);
}

// A folder that holds a checkpoint is another run: a second train into it without --resume is
// refused before it writes anything (it used to drop the old log at once and replace the
// checkpoint at its first save); --fresh starts over, replacing it; both flags are an error; and
// while another run holds the folder, nothing starts in it.
TEST(Trainer, AFolderWithACheckpointIsRefusedUnlessResumedOrFresh) {
  const TrainConfig c = tiny_train_config();
  const TrainResult first = train_steps(c, "refuse", 1);
  TrainRunOptions o;
  o.out_dir = fs::path(first.checkpoint).parent_path().string();
  o.progress = false;
  const std::string log = io_read_file(o.out_dir + "/train_log.csv"), ckpt = io_read_file(first.checkpoint);
  o.max_steps = 2;
  const std::string error = test::error_message([&] { train_run(c, o); });
  EXPECT_EQ(error.rfind(first.checkpoint + " exists (an earlier run in " + o.out_dir + "): pass --resume", 0), 0u) << error;
  EXPECT_EQ(io_read_file(o.out_dir + "/train_log.csv"), log);
  EXPECT_EQ(io_read_file(first.checkpoint), ckpt);
  o.resume = o.fresh = true;
  EXPECT_NE(test::error_message([&] { train_run(c, o); }).find("exclude each other"), std::string::npos);
  o.resume = false;
  o.max_steps = 1;
  std::string probe;  // the folder is held while the run writes into it
  o.after_write = [&](const std::string&) {
    if (probe.empty()) probe = test::error_message([&] { io_lock_folder(o.out_dir, "a probe"); });
  };
  const TrainResult again = train_run(c, o);  // fresh: the same single step from scratch
  o.after_write = nullptr;
  EXPECT_NE(probe.find("in use by another cotreg process"), std::string::npos) << probe;
  EXPECT_EQ(again.log.size(), 1u);
  EXPECT_EQ(io_read_file(again.checkpoint), ckpt);
  EXPECT_EQ(io_read_file(o.out_dir + "/train_log.csv").size(), log.size());
  // A run in progress in the folder (its lock held) refuses a second one, even with --resume.
  {
    const FolderLock running = io_lock_folder(o.out_dir, "a run in progress");
    o.fresh = false;
    o.resume = true;
    const std::string busy = test::error_message([&] { train_run(c, o); });
    EXPECT_NE(busy.find(o.out_dir + ": in use by another cotreg process (pid " + std::to_string(::getpid()) +
                        ": a run in progress)"), std::string::npos) << busy;
  }
  fs::remove_all(o.out_dir);
}

// A training step gives the same bits on one and two threads: every parallel loop of the step
// (KPConv, norms, GEMMs, distances, reductions, attention) owns its outputs or merges in a fixed
// order. The widths and points are raised above the ops' threading thresholds (65 536 entries),
// so their parallel paths run: stage 0 holds about 2 x 2000 points x 32 channels.
TEST(Trainer, OneAndTwoThreadsTrainTheSameWeightsBitForBit) {
  TrainConfig c = tiny_train_config();
  c.model.backbone.first_feats = 32;
  c.model.backbone.bottleneck = 64;
  c.model.backbone.pyramid.first_voxel = 0.08;
  c.crop.voxel = 0.08;
  c.max_points = 2500;
  const auto run_with = [&](int threads, const std::string& name) {
    const test::OmpThreads scope(threads);
    return train_steps(c, name, 2);
  };
  const TrainResult one = run_with(1, "threads1"), two = run_with(2, "threads2");
  ASSERT_EQ(one.log.size(), 2u);
  ASSERT_EQ(two.log.size(), 2u);
  for (size_t k = 0; k < one.log.size(); ++k) {
    EXPECT_EQ(one.log[k].pair, two.log[k].pair);
    EXPECT_EQ(one.log[k].loss.total, two.log[k].loss.total) << "step " << k;
    EXPECT_EQ(one.log[k].grad_norm, two.log[k].grad_norm) << "step " << k;
  }
  const nn::Checkpoint a = nn::checkpoint_load(one.checkpoint), b = nn::checkpoint_load(two.checkpoint);
  ASSERT_EQ(a.params.size(), b.params.size());
  for (size_t k = 0; k < a.params.size(); ++k) EXPECT_EQ(a.params[k].values, b.params[k].values) << a.params[k].name;
  ASSERT_EQ(a.optimizer_state.size(), b.optimizer_state.size());
  for (size_t k = 0; k < a.optimizer_state.size(); ++k)
    EXPECT_EQ(a.optimizer_state[k].values, b.optimizer_state[k].values) << a.optimizer_state[k].name;
  EXPECT_EQ(io_read_file(one.model_file), io_read_file(two.model_file));
  fs::remove_all(fs::path(one.checkpoint).parent_path());
  fs::remove_all(fs::path(two.checkpoint).parent_path());
}

// lr = lr0 * decay^epoch (paper: 0.99 per epoch): logged per step, and applied from the second
// epoch on: a run with decay 0.5 and one with decay 1 take the same first epoch (2 items, 2
// steps: equal losses, including step 2's, computed after epoch 0's updates) and then part.
TEST(Trainer, LearningRateDecaysOncePerEpoch) {
  TrainConfig c = tiny_train_config();
  c.lr_decay = 0.5;
  TrainConfig flat = c;
  flat.lr_decay = 1.0;
  const TrainResult d = train_steps(c, "lr_decay", 3), f = train_steps(flat, "lr_flat", 3);
  ASSERT_EQ(d.log.size(), 3u);
  ASSERT_EQ(f.log.size(), 3u);
  for (int s = 0; s < 3; ++s) {
    EXPECT_EQ(d.log[s].epoch, s / 2) << "step " << s;
    EXPECT_NEAR(d.log[s].lr, c.lr * std::pow(0.5, s / 2), 1e-15) << "step " << s;
    EXPECT_EQ(f.log[s].lr, c.lr) << "step " << s;
    EXPECT_EQ(d.log[s].loss.total, f.log[s].loss.total) << "step " << s;
  }
  const nn::Checkpoint a = nn::checkpoint_load(d.checkpoint), b = nn::checkpoint_load(f.checkpoint);
  ASSERT_EQ(a.params.size(), b.params.size());
  bool differ = false;
  for (size_t k = 0; k < a.params.size(); ++k) differ = differ || a.params[k].values != b.params[k].values;
  EXPECT_TRUE(differ) << "the third step (epoch 1) must use the decayed rate";
  fs::remove_all(fs::path(d.checkpoint).parent_path());
  fs::remove_all(fs::path(f.checkpoint).parent_path());
}

// Gradient accumulation averages the micro-batches' gradients. Two items that are the same
// posed pair, without augmentation or a point cap, make both micro-batches the same sample; with
// every coarse positive taken (train_coarse_samples above their count) the loss seed does not
// matter, so both gradients are g and the step's gradient norm is |g|, that of accumulate 1 on
// one of them (a sum would log 2|g|). Not bit for bit: the second backward adds its terms one by
// one onto the first's sums. (The weights are no check here: Adam's first step hardly depends on
// the gradient's scale.) (accumulate above the items per epoch is refused, so one item no longer
// serves: AccumulateAboveTheItemsPerEpochIsRefused.)
TEST(Trainer, AccumulationAveragesTheMicroBatchGradients) {
  const test::TempDir dir("trainer_acc");
  const std::string cloud =
      std::string(COTREG_DATA_DIR) + "/single_scans_unposed/sunrgbd_000017_view.ply";
  const std::string pair = cloud + " " + cloud + " 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n";
  io_write_file_atomic(dir.file("one.txt"), pair);
  io_write_file_atomic(dir.file("two.txt"), pair + pair);
  TrainConfig c = tiny_train_config();
  c.scans.clear();
  c.pair_lists = {dir.file("one.txt")};
  c.augment_rotation_deg = 0;
  c.max_points = 0;
  c.model.train_coarse_samples = 100000;
  TrainConfig acc = c;
  acc.pair_lists = {dir.file("two.txt")};
  acc.accumulate = 2;
  const TrainResult one = train_steps(c, "acc1", 1), two = train_steps(acc, "acc2", 1);
  ASSERT_EQ(one.log.size(), 1u);
  ASSERT_EQ(two.log.size(), 1u);
  EXPECT_EQ(std::count(two.log[0].pair.begin(), two.log[0].pair.end(), '+'), 1) << two.log[0].pair;
  EXPECT_GT(one.log[0].grad_norm, 0.0);
  EXPECT_EQ(two.log[0].loss.total, one.log[0].loss.total);
  EXPECT_NEAR(two.log[0].grad_norm, one.log[0].grad_norm, 1e-5 * one.log[0].grad_norm);
  fs::remove_all(fs::path(one.checkpoint).parent_path());
  fs::remove_all(fs::path(two.checkpoint).parent_path());
}

// Parameter averaging is a shadow of the run: the steps (losses, last iterate) are those of a run
// without it, model.bin holds the checkpoint's averages, and a killed run resumes to the same
// average bit for bit.
TEST(Trainer, AveragingLeavesTheStepsUnchangedSavesTheAverageAndResumes) {
  const TrainConfig plain = tiny_train_config();
  TrainConfig avg = plain;
  avg.average_decay = 0.5;
  EXPECT_FALSE(train_config_to_json(plain).contains("average_decay"));  // older run configs stay byte-identical
  EXPECT_EQ(train_config_from_json(train_config_to_json(avg), "avg.json").average_decay, 0.5);
  nlohmann::json bad = train_config_to_json(avg);
  bad["average_decay"] = 1.0;
  EXPECT_THROW(train_config_from_json(bad, "one.json"), Error);

  TrainRunOptions o;
  o.out_dir = temp_dir("avg_plain");
  o.max_steps = 4;
  o.progress = false;
  const TrainResult a = train_run(plain, o);
  EXPECT_TRUE(a.model_last_file.empty());
  TrainRunOptions oa = o;
  oa.out_dir = temp_dir("avg_full");
  const TrainResult b = train_run(avg, oa);
  ASSERT_EQ(b.log.size(), a.log.size());
  for (size_t k = 0; k < a.log.size(); ++k) EXPECT_EQ(a.log[k].loss.total, b.log[k].loss.total) << "step " << k;
  ASSERT_FALSE(b.model_last_file.empty());
  EXPECT_EQ(io_read_file(b.model_last_file), io_read_file(a.model_file)) << "the last iterate is the plain run's model";
  const nn::Checkpoint ck = nn::checkpoint_load(b.checkpoint), model = nn::checkpoint_load(b.model_file);
  EXPECT_EQ(ck.average_updates, 4);
  ASSERT_FALSE(ck.averages.empty());
  for (const nn::TensorRecord& r : ck.averages) {
    const std::string name = r.name.substr(4);  // "avg."
    const auto it = std::find_if(model.params.begin(), model.params.end(), [&](const nn::TensorRecord& m) { return m.name == name; });
    ASSERT_NE(it, model.params.end()) << name;
    EXPECT_EQ(it->values, r.values) << name;
  }
  EXPECT_NE(io_read_file(b.model_file), io_read_file(a.model_file));
  // --model CHECKPOINT of an averaging run is its average too.
  const CotregModel from_ckpt = cotreg_model_load(b.checkpoint), from_model = cotreg_model_load(b.model_file);
  const nn::NamedParams pc = cotreg_model_parameters(from_ckpt), pm = cotreg_model_parameters(from_model);
  ASSERT_EQ(pc.size(), pm.size());
  for (size_t k = 0; k < pc.size(); ++k) EXPECT_EQ(pc.tensors[k].to_vector(), pm.tensors[k].to_vector()) << pc.names[k];

  TrainRunOptions op = oa;
  op.out_dir = temp_dir("avg_part");
  const TrainResult c = train_killed_and_resumed(avg, op, 2, 4);
  ASSERT_EQ(c.log.size(), 2u);
  EXPECT_EQ(io_read_file(c.model_file), io_read_file(b.model_file));
  EXPECT_EQ(io_read_file(c.model_last_file), io_read_file(b.model_last_file));
  EXPECT_THROW(train_run(plain, op), Error);  // the plain config is another run
  for (const auto& d : {o.out_dir, oa.out_dir, op.out_dir}) fs::remove_all(d);
}

// Validation after each epoch reads no training randomness: the losses and weights are those of a
// run without it, and a checkpoint written without validation resumes with it switched on.
TEST(Trainer, ValidationEachEpochLeavesTrainingUnchanged) {
  // Two threads: validation runs the OT, which once switched Eigen's own GEMM threading on for
  // the rest of the process (docs/decisions.md, "Threads and tests"); at 1 thread that is invisible.
  const test::OmpThreads threads(2);
  const TrainConfig plain = tiny_train_config();
  TrainRunOptions o;
  o.out_dir = temp_dir("noval");
  o.max_steps = 4;
  o.progress = false;
  const TrainResult a = train_run(plain, o);

  TrainConfig with = plain;
  const std::string cloud = std::string(COTREG_DATA_DIR) + "/single_scans_unposed/sunrgbd_000017_view.ply";
  const std::string list = temp_dir("list") + ".txt";
  io_write_file_atomic(list, cloud + " " + cloud + " 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n");
  // A relative dataset path is read from data_dir, not from the cwd: the list's path from there,
  // through data_dir's 3dmatch/ folder so that no cwd but data_dir resolves it (a "../" run from
  // a shallower cwd would otherwise stop at / and still reach /tmp).
  with.validation.dataset = "3dmatch/../" + fs::relative(list, with.data_dir).string();
  ASSERT_FALSE(fs::path(with.validation.dataset).is_absolute());
  TrainRunOptions ov = o;
  ov.out_dir = temp_dir("val");
  const TrainResult b = train_run(with, ov);
  ASSERT_EQ(b.log.size(), a.log.size());
  for (size_t k = 0; k < a.log.size(); ++k) EXPECT_EQ(a.log[k].loss.total, b.log[k].loss.total) << "step " << k;
  ASSERT_EQ(b.validation.size(), 2u);  // 2 items -> 2 steps per epoch -> after steps 2 and 4
  EXPECT_EQ(b.validation[0].step, 2);
  EXPECT_EQ(b.validation[1].epoch, 2);
  EXPECT_EQ(b.validation[1].result.evaluated, 1);
  const std::string vcsv = io_read_file(ov.out_dir + "/validation.csv");
  EXPECT_EQ(std::count(vcsv.begin(), vcsv.end(), '\n'), 3);

  // Killed after the first validation and resumed: the row before the checkpoint is kept (read
  // back for the plot), the later one recomputed, and validation.csv equals the uninterrupted
  // run's but for the seconds column.
  TrainRunOptions ok = o;
  ok.out_dir = temp_dir("killed_val");
  const TrainResult k = train_killed_and_resumed(with, ok, 2, 4);
  ASSERT_EQ(k.validation.size(), 1u);
  EXPECT_EQ(k.validation[0].step, 4);
  const auto without_seconds = [](const std::string& csv) { return csv_without_column(csv, kValidationSeconds); };
  EXPECT_EQ(without_seconds(io_read_file(ok.out_dir + "/validation.csv")), without_seconds(vcsv));
  // The plot is drawn from every row, the kept one parsed back from the CSV: the same picture.
  EXPECT_EQ(io_read_file(ok.out_dir + "/validation.png"), io_read_file(ov.out_dir + "/validation.png"));

  TrainRunOptions oc = o;
  oc.out_dir = temp_dir("resume_val");
  oc.max_steps = 2;
  train_run(plain, oc);
  oc.resume = true;
  oc.max_steps = 4;
  const TrainResult c = train_run(with, oc);
  ASSERT_EQ(c.log.size(), 2u);
  EXPECT_EQ(c.log[1].loss.total, a.log[3].loss.total);
  // The checkpoint's step 2 ends an epoch, and its validation row is missing: validated on resume
  // from the checkpoint's weights, so validation.csv holds what the validated run's holds.
  ASSERT_EQ(c.validation.size(), 2u);
  EXPECT_EQ(c.validation[0].step, 2);
  EXPECT_EQ(without_seconds(io_read_file(oc.out_dir + "/validation.csv")), without_seconds(vcsv));
  for (const auto& d : {o.out_dir, ov.out_dir, ok.out_dir, oc.out_dir}) fs::remove_all(d);
  fs::remove(list);
}


// A run killed between any two of its file writes resumes to the files of the uninterrupted run:
// the train log, validation.csv (but for their seconds columns), both plots, the checkpoint and
// model.bin. Each kill is the after_write hook throwing right after the k-th write, for every k.
TEST(Trainer, AKillBetweenAnyTwoFileWritesResumesToTheUninterruptedRunsFiles) {
  TrainConfig c = tiny_train_config();
  c.checkpoint_every = 1;
  const std::string cloud = std::string(COTREG_DATA_DIR) + "/single_scans_unposed/sunrgbd_000017_view.ply";
  const std::string list = temp_dir("kill_list") + ".txt";
  io_write_file_atomic(list, cloud + " " + cloud + " 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n");
  c.validation.dataset = list;
  const auto log_of = [](const std::string& dir) {
    return csv_without_column(io_read_file(dir + "/train_log.csv"), kTrainLogSeconds);
  };
  const auto val_of = [](const std::string& dir) {
    return csv_without_column(io_read_file(dir + "/validation.csv"), kValidationSeconds);
  };
  TrainRunOptions full;
  full.out_dir = temp_dir("kill_full");
  full.max_steps = 4;
  full.progress = false;
  std::vector<std::string> writes;
  full.after_write = [&](const std::string& path) { writes.push_back(fs::path(path).filename().string()); };
  train_run(c, full);
  // config, then per step log + curves + checkpoint, validation csv + png after steps 2 and 4, model.
  ASSERT_EQ(writes.size(), 1u + 4 * 3 + 2 * 2 + 1);
  EXPECT_EQ(writes[1], "train_log.csv");
  EXPECT_EQ(writes[3], "checkpoint.bin");
  EXPECT_EQ(writes.back(), "model.bin");
  const auto read = [](const std::string& dir, const std::string& name) { return io_read_file(dir + "/" + name); };

  struct Killed {};
  for (size_t k = 1; k < writes.size(); ++k) {
    TrainRunOptions o = full;
    o.out_dir = temp_dir("kill_" + std::to_string(k));
    size_t n = 0;
    o.after_write = [&](const std::string&) {
      if (++n == k) throw Killed{};
    };
    EXPECT_THROW(train_run(c, o), Killed) << "write " << k;
    o.after_write = nullptr;
    o.resume = io_is_file(o.out_dir + "/checkpoint.bin");  // killed before the first: start afresh
    train_run(c, o);
    SCOPED_TRACE("killed after write " + std::to_string(k) + " (" + writes[k - 1] + ")");
    EXPECT_EQ(log_of(o.out_dir), log_of(full.out_dir));
    EXPECT_EQ(val_of(o.out_dir), val_of(full.out_dir));
    EXPECT_EQ(read(o.out_dir, "validation.png"), read(full.out_dir, "validation.png"));
    EXPECT_EQ(read(o.out_dir, "train_curves.png"), read(full.out_dir, "train_curves.png"));
    EXPECT_EQ(read(o.out_dir, "model.bin"), read(full.out_dir, "model.bin"));
    const nn::Checkpoint a = nn::checkpoint_load(o.out_dir + "/checkpoint.bin");
    const nn::Checkpoint b = nn::checkpoint_load(full.out_dir + "/checkpoint.bin");
    EXPECT_EQ(a.step, b.step);
    ASSERT_EQ(a.params.size(), b.params.size());
    for (size_t p = 0; p < a.params.size(); ++p) EXPECT_EQ(a.params[p].values, b.params[p].values) << a.params[p].name;
    fs::remove_all(o.out_dir);
  }
  fs::remove_all(full.out_dir);
  fs::remove(list);
}

// A pair list holding only a comment, or a dataset whose pairs.txt is empty, gives no training
// item: refused before anything is written, naming the entry. It used to divide by the zero items
// per epoch (SIGFPE, no message).
TEST(Trainer, AnEntryWithoutPairsIsRefusedBeforeTraining) {
  const test::TempDir dir("trainer_no_items");
  io_write_file_atomic(dir.file("list.txt"), "# nothing\n");
  fs::create_directories(dir.file("ds"));
  io_write_file_atomic(dir.file("ds/pairs.txt"), "");
  TrainConfig c = tiny_train_config();
  c.scans.clear();
  c.pair_lists = {dir.file("list.txt")};
  TrainRunOptions o;
  o.out_dir = dir.file("out");
  o.progress = false;
  const std::string list = test::error_message([&] { train_run(c, o); });
  EXPECT_EQ(list, dir.file("list.txt") + ": no training items (the pair list holds no pairs)");
  EXPECT_FALSE(fs::exists(dir.file("out/config.json")));
  EXPECT_FALSE(fs::exists(dir.file("out/checkpoint.bin")));
  c.pair_lists.clear();
  c.datasets = {dir.file("ds")};
  const std::string ds = test::error_message([&] { train_run(c, o); });
  EXPECT_EQ(ds, dir.file("ds") + ": no training items (the dataset lists no pairs)");
  // Beside an entry with items it is still refused: it was meant to hold pairs.
  c = tiny_train_config();
  c.pair_lists = {dir.file("list.txt")};
  EXPECT_EQ(test::error_message([&] { train_items(c); }), list);
}

// accumulate above the items drawn per epoch would take some items twice and others once in a
// step (3 items, accumulate 8: weights 3:3:2): refused before training, naming both numbers.
TEST(Trainer, AccumulateAboveTheItemsPerEpochIsRefused) {
  const test::TempDir dir("trainer_accumulate");
  TrainConfig c = tiny_train_config();  // 2 items
  c.accumulate = 3;
  TrainRunOptions o;
  o.out_dir = dir.file("out");
  o.max_steps = 1;
  o.progress = false;
  std::string msg = test::error_message([&] { train_run(c, o); });
  EXPECT_NE(msg.find("accumulate 3 is more than the 2 training items drawn per epoch"),
            std::string::npos)
      << msg;
  EXPECT_FALSE(fs::exists(dir.file("out/checkpoint.bin")));
  c.accumulate = 2;
  c.max_pairs_per_epoch = 1;
  msg = test::error_message([&] { train_run(c, o); });
  EXPECT_NE(
      msg.find(
          "accumulate 2 is more than the 1 training items drawn per epoch (max_pairs_per_epoch)"),
      std::string::npos)
      << msg;
  // Up to the items per epoch is a schedule: 5 items, accumulate 2 -> 2 steps, one item left out.
  c.max_pairs_per_epoch = 0;
  const TrainSchedule s = train_schedule(c, 5);
  EXPECT_EQ(s.per_epoch, 5);
  EXPECT_EQ(s.steps_per_epoch, 2);
  EXPECT_EQ(s.total_steps, 2 * c.epochs);
  EXPECT_THROW(train_schedule(c, 0), Error);
}

// A validation set that does not exist, or holds no pair, stops the run before its first step:
// it used to be opened only after the first epoch, when that epoch's work was done.
TEST(Trainer, AMissingOrEmptyValidationSetIsRefusedBeforeTraining) {
  const test::TempDir dir("trainer_val_missing");
  io_write_file_atomic(dir.file("empty.txt"), "# no pairs\n");
  TrainConfig c = tiny_train_config();
  TrainRunOptions o;
  o.out_dir = dir.file("out");
  o.max_steps = 1;
  o.progress = false;
  c.validation.dataset = dir.file("missing");
  const std::string missing = test::error_message([&] { train_run(c, o); });
  EXPECT_NE(missing.find(dir.file("missing")), std::string::npos) << missing;
  EXPECT_FALSE(fs::exists(dir.file("out/checkpoint.bin")));
  EXPECT_FALSE(fs::exists(dir.file("out/train_log.csv")));
  c.validation.dataset = dir.file("empty.txt");
  const std::string empty = test::error_message([&] { train_run(c, o); });
  EXPECT_NE(empty.find(dir.file("empty.txt")), std::string::npos) << empty;
  EXPECT_FALSE(fs::exists(dir.file("out/checkpoint.bin")));
}

// validation.png's success fraction has the IR's and FMR's denominator: every pair, an errored
// one a failure. 1 success of 2 evaluated pairs and 2 errors is 0.25 (it was drawn as 0.5).
TEST(Trainer, TheValidationPlotCountsAnErroredPairAsAFailure) {
  TrainValidationLog v;
  v.step = 4;
  v.result.evaluated = 2;
  v.result.errors = 2;
  v.result.success_rmse = 1;
  v.result.mean_ir = 0.1;
  v.result.fmr = 0.25;
  TrainValidationLog none = v;  // every pair errored: 0, not a division by zero
  none.step = 8;
  none.result.evaluated = none.result.success_rmse = 0;
  const PlotSpec s = validation_plot_spec({v, none});
  const auto it = std::find_if(s.series.begin(), s.series.end(), [](const PlotSeries& p) {
    return p.name == "success (RMSE < 0.2 m)";
  });
  ASSERT_NE(it, s.series.end());
  ASSERT_EQ(it->y.size(), 2u);
  EXPECT_NEAR(it->y[0], 0.25, 1e-12);
  EXPECT_NEAR(it->y[1], 0.0, 1e-12);
  EXPECT_EQ(s.series.size(), 3u);  // no official RR without gt.info
}

// A ground truth the loaders accept (rigid to kGtRigidTolerance, 1e-2: a file's rounding) trains:
// one printed to 3 decimals (deviation ~5e-4, beyond the loss's 1e-4) is projected onto the
// nearest rigid transform at load. It used to stop the run at that pair, at every resume.
// A ground truth within the loss's tolerance is kept bit for bit (recorded runs reproduce).
TEST(Trainer, AGroundTruthTheLoaderAcceptsTrains) {
  const test::TempDir dir("trainer_rounded_gt");
  const std::string cloud =
      std::string(COTREG_DATA_DIR) + "/single_scans_unposed/sunrgbd_000017_view.ply";
  // 0.3 rad about z, printed to 3 decimals; a scaled identity within the loss's tolerance.
  const std::string rounded = "0.955 -0.296 0 0.1 0.296 0.955 0 0 0 0 1 0 0 0 0 1";
  const std::string close = "1.00002 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1";
  io_write_file_atomic(dir.file("list.txt"), cloud + " " + cloud + " " + rounded + "\n" + cloud +
                                                 " " + cloud + " " + close + "\n");
  TrainConfig c = tiny_train_config();
  c.scans.clear();
  c.pair_lists = {dir.file("list.txt")};
  const std::vector<TrainItem> items = train_items(c);
  ASSERT_EQ(items.size(), 2u);
  const std::vector<PairEntry> given = pair_list_read(dir.file("list.txt"));
  ASSERT_GT(transform_rigid_deviation(given[0].T), kLossRigidTolerance);
  EXPECT_LT(transform_rigid_deviation(items[0].T), 1e-12);
  EXPECT_LT((items[0].T - given[0].T).cwiseAbs().maxCoeff(), 1e-3);  // the rounding, no more
  EXPECT_EQ(items[0].T(0, 3), 0.1);                                  // the translation as given
  EXPECT_TRUE(items[1].T == given[1].T);
  TrainRunOptions o;
  o.out_dir = dir.file("out");
  o.max_steps = 1;
  o.progress = false;
  c.pair_lists = {dir.file("list.txt")};
  c.max_pairs_per_epoch = 1;
  const TrainResult r =
      train_run(c, o);  // threw "cotreg_loss: the ground-truth transform is not rigid"
  ASSERT_EQ(r.log.size(), 1u);
  EXPECT_TRUE(std::isfinite(r.log[0].loss.total));
}

// A crop pair below min_points is drawn again from a derived seed, the same draws every time: a
// 100-point scan whose crops hold 59-83 points before resampling (a quarter of the draws fall
// below 64) gives a sample in every epoch, twice the same. It used to stop the run for good at the
// first small draw ("crop pair too small"), at every resume. A scan that never gives a big enough
// crop is named after the bounded number of draws.
TEST(Trainer, ATooSmallCropIsRedrawnDeterministically) {
  const test::TempDir dir("trainer_small_scan");
  Rng rng(7);
  PointCloud scan, tiny;
  scan.points.resize(100, 3);
  for (Eigen::Index i = 0; i < scan.points.rows(); ++i)
    for (int k = 0; k < 3; ++k)
      scan.points(i, k) = static_cast<float>(rng.uniform(0.0, 3.0));  // ~1 point per voxel
  tiny.points = scan.points.topRows(20);
  ply_write(dir.file("small.ply"), scan);
  ply_write(dir.file("tiny.ply"), tiny);
  TrainConfig c = tiny_train_config();
  c.data_dir = dir.path;
  c.scans = {"small.ply"};
  const std::vector<TrainItem> items = train_items(c);
  ASSERT_EQ(items.size(), 1u);
  int small_first_draws = 0;
  CropPairOptions o = c.crop;
  o.voxel = c.model.backbone.pyramid.first_voxel;
  for (int64_t epoch = 0; epoch < 20; ++epoch) {
    SCOPED_TRACE("epoch " + std::to_string(epoch));
    const TrainSample a = train_sample_make(c, items[0], epoch),
                      b = train_sample_make(c, items[0], epoch);
    EXPECT_GE(a.source.rows(), 64);
    EXPECT_GE(a.target.rows(), 64);
    EXPECT_TRUE(a.source == b.source && a.target == b.target && a.T == b.T);
    CropPair
        p;  // how often a single draw is too small on this scan (seeded like the samples' crops)
    small_first_draws +=
        !crop_pair_try_make(scan, o, rng_stream_seed(99, static_cast<uint64_t>(epoch)), "s", &p);
  }
  EXPECT_GT(small_first_draws, 0)
      << "the scan must give small draws for this test to mean anything";
  c.scans = {"tiny.ply"};
  const std::string msg = test::error_message([&] { train_sample_make(c, train_items(c)[0], 0); });
  EXPECT_EQ(
      msg.rfind(dir.file("tiny.ply") + ": 10 crop pairs drawn were all too small (the last ", 0),
      0u)
      << msg;
  EXPECT_NE(msg.find("need 64); the scan is too small for the voxel 0.15 m"), std::string::npos)
      << msg;
}

// TrainOutputFiles lists every file a run writes (one with validation and averaging writes each
// of them), and a --fresh run leaves none of the replaced run's: its validation.csv and plot, its
// model_last.bin are gone when the new run writes none, the rest are the new run's. They used to
// stay beside the new run's files.
TEST(Trainer, AFreshRunLeavesNoFileOfTheRunItReplaces) {
  const test::TempDir dir("trainer_fresh_files");
  const std::string cloud =
      std::string(COTREG_DATA_DIR) + "/single_scans_unposed/sunrgbd_000017_view.ply";
  io_write_file_atomic(dir.file("val.txt"),
                       cloud + " " + cloud + " 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n");
  TrainConfig all = tiny_train_config();
  all.average_decay = 0.5;
  all.validation.dataset = dir.file("val.txt");
  TrainRunOptions o;
  o.out_dir = dir.file("all");
  o.max_steps = 1;
  o.progress = false;
  std::set<std::string> written;
  o.after_write = [&](const std::string& path) { written.insert(path); };
  train_run(all, o);
  const std::vector<std::string> listed = train_output_files(o.out_dir).all();
  EXPECT_EQ(written, std::set<std::string>(listed.begin(), listed.end()));

  // The replaced run: a file of every name, none of them the new run's.
  o.out_dir = dir.file("fresh");
  o.after_write = nullptr;
  const TrainOutputFiles files = train_output_files(o.out_dir);
  fs::create_directories(o.out_dir);
  for (const std::string& f : files.all()) io_write_file_atomic(f, "the replaced run\n");
  o.fresh = true;
  train_run(tiny_train_config(), o);  // no validation, no averaging
  for (const std::string& f : {files.validation_csv, files.validation_png, files.model_last})
    EXPECT_FALSE(fs::exists(f)) << f;
  for (const std::string& f :
       {files.config, files.checkpoint, files.model, files.log, files.curves})
    EXPECT_NE(io_read_file(f), "the replaced run\n") << f;
}

// A refused resume names the keys that differ, nested ones with their object. checkpoint_every
// does not change training (it only decides where a run can resume), so a resume may change it,
// and data_dir is compared lexically ("data/" is "data"): resumed that way, the run ends with the
// uninterrupted run's weights. Both used to be refused as "a different training config".
TEST(Trainer, ResumeNamesTheDifferingKeyAndAllowsAnotherCheckpointEvery) {
  const test::TempDir dir("trainer_resume_keys");
  TrainConfig c = tiny_train_config();
  c.checkpoint_every = 1;
  TrainRunOptions o;
  o.out_dir = dir.file("part");
  o.max_steps = 1;
  o.progress = false;
  train_run(c, o);
  o.resume = true;
  o.max_steps = 2;
  TrainConfig other = c;
  other.lr = 2e-3;
  std::string msg = test::error_message([&] { train_run(other, o); });
  EXPECT_NE(msg.find(o.out_dir +
                     "/checkpoint.bin: written with a different training config (lr (0.001 in the "
                     "checkpoint, 0.002 now)); refusing to resume"),
            std::string::npos)
      << msg;
  other = c;
  other.model.patch_k = 8;
  other.epochs = 4;
  msg = test::error_message([&] { train_run(other, o); });
  EXPECT_NE(
      msg.find(
          "(epochs (3 in the checkpoint, 4 now); model.patch_k (16 in the checkpoint, 8 now))"),
      std::string::npos)
      << msg;

  TrainConfig resumed = c;
  resumed.checkpoint_every = 0;
  resumed.data_dir += "/";
  const TrainResult r = train_run(resumed, o);
  ASSERT_EQ(r.log.size(), 1u);
  TrainConfig plain = c;
  plain.checkpoint_every = 0;
  TrainRunOptions full = o;
  full.out_dir = dir.file("full");
  full.resume = false;
  const TrainResult f = train_run(plain, full);
  ASSERT_EQ(f.log.size(), 2u);
  EXPECT_EQ(r.log[0].loss.total, f.log[1].loss.total);
  const nn::Checkpoint a = nn::checkpoint_load(r.checkpoint), b = nn::checkpoint_load(f.checkpoint);
  ASSERT_EQ(a.params.size(), b.params.size());
  for (size_t k = 0; k < a.params.size(); ++k)
    EXPECT_EQ(a.params[k].values, b.params[k].values) << a.params[k].name;
}

// A resume over other training items (a pair list edited since) is refused: the checkpoint
// records their count and digest. A checkpoint written before that record is checked by its
// epoch: step 2 ends epoch 0 of a 2-item run, and with 3 items it would lie in epoch 0, not 1.
// Both used to resume, remapping the steps onto other epochs, items and learning rates.
TEST(Trainer, ResumeRefusesAChangedTrainingSet) {
  const test::TempDir dir("trainer_resume_items");
  const std::string cloud =
      std::string(COTREG_DATA_DIR) + "/single_scans_unposed/sunrgbd_000017_view.ply";
  const std::string pair = cloud + " " + cloud + " 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n";
  const std::string list = dir.file("list.txt");
  io_write_file_atomic(list, pair + pair);
  TrainConfig c = tiny_train_config();
  c.scans.clear();
  c.pair_lists = {list};
  c.augment_rotation_deg = 0;
  TrainRunOptions o;
  o.out_dir = dir.file("out");
  o.max_steps = 2;
  o.progress = false;
  train_run(c, o);  // epoch 0: steps 0 and 1; checkpoint.bin holds step 2, epoch 1
  o.resume = true;
  o.max_steps = 3;
  io_write_file_atomic(list, pair + pair + pair);
  std::string msg = test::error_message([&] { train_run(c, o); });
  EXPECT_NE(
      msg.find(o.out_dir + "/checkpoint.bin: trained on other training items (2 items, digest "),
      std::string::npos)
      << msg;
  EXPECT_NE(msg.find("; the config now gives 3, digest "), std::string::npos) << msg;
  // As many items, one ground truth edited: refused too.
  io_write_file_atomic(list, pair + cloud + " " + cloud + " 1 0 0 0.5 0 1 0 0 0 0 1 0 0 0 0 1\n");
  msg = test::error_message([&] { train_run(c, o); });
  EXPECT_NE(msg.find("trained on other training items (2 items"), std::string::npos) << msg;
  // A checkpoint without the record (older runs): the epoch it stores is checked.
  nn::Checkpoint ck = nn::checkpoint_load(o.out_dir + "/checkpoint.bin");
  nlohmann::json j = nlohmann::json::parse(ck.config);
  j.erase("training_items");
  ck.config = j.dump(2);
  nn::checkpoint_save(o.out_dir + "/checkpoint.bin", ck);
  io_write_file_atomic(list, pair + pair + pair);
  msg = test::error_message([&] { train_run(c, o); });
  EXPECT_NE(msg.find("holds step 2 of epoch 1, but with the config's 3 steps per epoch that step "
                     "is in epoch 0"),
            std::string::npos)
      << msg;
  // The unchanged list resumes (the old checkpoint too).
  io_write_file_atomic(list, pair + pair);
  EXPECT_EQ(train_run(c, o).log.size(), 1u);
}

// Items whose file names collide (x.ply->y.ply in folders a and b, as rgbd_sequence's frames and
// rgbd_tabletop_box's do) are named by their paths under data_dir, in the log and in the seed of
// their draws, so they no longer get the same augmentation every epoch; the same pair listed twice
// gets " #2". An item whose file names are unique keeps its name, and so its draws.
TEST(Trainer, ItemsWithCollidingFileNamesGetTheirPathsAsNamesAndTheirOwnDraws) {
  const test::TempDir dir("trainer_names");
  PointCloud cloud;
  Rng rng(3);
  cloud.points.resize(400, 3);
  for (Eigen::Index i = 0; i < cloud.points.rows(); ++i)
    for (int k = 0; k < 3; ++k) cloud.points(i, k) = static_cast<float>(rng.uniform(0.0, 3.0));
  for (const char* f : {"a/x.ply", "a/y.ply", "b/x.ply", "b/y.ply", "c/z.ply", "c/w.ply"}) {
    fs::create_directories(fs::path(dir.file(f)).parent_path());
    ply_write(dir.file(f), cloud);
  }
  const std::string I = " 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n";
  io_write_file_atomic(dir.file("list.txt"), dir.file("a/x.ply") + " " + dir.file("a/y.ply") + I +
                                                 dir.file("b/x.ply") + " " + dir.file("b/y.ply") +
                                                 I + dir.file("c/z.ply") + " " +
                                                 dir.file("c/w.ply") + I + dir.file("b/x.ply") +
                                                 " " + dir.file("b/y.ply") + I);
  TrainConfig c = tiny_train_config();
  c.data_dir = dir.path + "/";
  c.scans.clear();
  c.pair_lists = {"list.txt"};
  const std::vector<TrainItem> items = train_items(c);
  ASSERT_EQ(items.size(), 4u);
  EXPECT_EQ(items[0].name(), "a/x.ply->a/y.ply");
  EXPECT_EQ(items[1].name(), "b/x.ply->b/y.ply");
  EXPECT_EQ(items[2].name(), "z.ply->w.ply");
  EXPECT_EQ(items[3].name(), "b/x.ply->b/y.ply #2");
  const TrainSample a = train_sample_make(c, items[0], 0), b = train_sample_make(c, items[1], 0);
  EXPECT_EQ(a.name, items[0].name());
  EXPECT_FALSE(a.T == b.T) << "the same draws for both folders";
  EXPECT_TRUE(items[2].label.empty());  // unique: its file-name form seeds its draws, as before
  TrainItem unlabelled = items[0];
  unlabelled.label.clear();
  EXPECT_EQ(unlabelled.name(), "x.ply->y.ply");
}

}  // namespace
}  // namespace cotreg
