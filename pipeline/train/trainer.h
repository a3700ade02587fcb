// `cotreg train`: trains COTReg on this machine with our own autodiff (paper Sec. 3.8 and
// "Implementation Details": Adam, lr 5e-4, exponential decay 0.99 per epoch, batch 1).
//
// Training data (docs/decisions.md, "Training data"):
//  - posed pairs: pair lists in our format (source, target, 4x4 GT) or dataset folders of
//    ../shared/data with a pairs.txt, converted by pairs_convert_dataset;
//  - generated pairs: crop_pair_make on single real scans (any readable cloud), fresh crops
//    every epoch from (seed, epoch, item).
// The 3DMatch pairs of ../shared/data/3dmatch/pairs.txt are the validation set: a config that
// lists them (or the 3dmatch folder) is rejected.
//
// Determinism and resume: every random choice is drawn from rng_stream_seed(seed, ...) of the
// global step or epoch, never from a running generator, so a run killed and resumed from its
// checkpoint computes exactly the steps an uninterrupted run computes (test:
// tests/pipeline/train/trainer_test.cc).
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "pipeline/io/plot.h"
#include "pipeline/model/cotreg.h"
#include "pipeline/train/crop_pairs.h"
#include "pipeline/train/validation.h"

namespace cotreg {

struct TrainConfig {
  CotregConfig model = CotregConfig::cpu_small();
  std::string data_dir = "../shared/data";  // relative entries below are resolved against it
  std::vector<std::string> datasets;        // folders with a pairs.txt (e.g. "rgbd_tabletop_box")
  std::vector<std::string> pair_lists;      // files in our pair-list format (docs/cli.md)
  std::vector<std::string> scans;           // single scans for generated crop pairs
  // Per-source scale factors, keyed by an entry of datasets, pair_lists or scans exactly as
  // written there: that source's clouds (and its ground-truth translations) are multiplied by
  // the factor before voxelising or cropping, e.g. 0.1 brings a LiDAR scan (tens of metres) to
  // the indoor model's range and 10 a Stanford bunny scan (15 cm) to furniture size
  // (docs/decisions.md, "Training data at other scales"). Absent = 1.
  std::map<std::string, double> scales;
  int crops_per_scan = 2;                   // generated pairs per scan and epoch
  std::map<std::string, int> scan_crops;    // per-scan override of crops_per_scan, keyed by the
                                            // entry of scans as written (mixes sources unevenly)
  CropPairOptions crop;                     // crop generator options (crop.voxel is ignored:
                                            // clouds are voxelised at the model's first voxel;
                                            // crop.measure_overlap too: never measured here)
  int epochs = 1;
  int max_pairs_per_epoch = 0;  // 0 = all items; else a seeded subset each epoch
  double lr = 5e-4;             // paper
  double lr_decay = 0.99;       // per epoch (paper)
  int accumulate = 1;           // micro-batches (pairs) per optimiser step
  double clip_norm = 0;         // global gradient-norm clip, 0 = off
  double weight_decay = 0;
  int max_points = 8000;        // per cloud after voxelisation (seeded subsample), 0 = no cap
  double augment_rotation_deg = 180;  // random rotation of the source (GT updated), 0 = off
  // Also rotate the source of generated crop pairs by augment_rotation_deg (about its centroid,
  // after the crop's own motions). false: the rotation and augment_noise apply to posed pairs
  // only and a crop pair's relative rotation comes from crop.max_rotation_deg alone (what every
  // config before session 5 trained with; kept so those runs reproduce).
  bool augment_crops = false;
  double augment_noise = 0.0;   // Gaussian noise sigma (m) added to both clouds, 0 = off
  int checkpoint_every = 0;     // also checkpoint every N optimiser steps (0: each epoch only)
  // Parameter averaging (nn/average.h): > 0 keeps an exponential moving average of the weights
  // with this decay (e.g. 0.999: about the last 1000 steps), updated after every optimiser step
  // and stored in the checkpoint. It does not change the training steps; model.bin then holds
  // the averaged weights, model_last.bin the last iterate, and validation scores the average.
  // 0 = off (written to the config only when on, so older runs still resume).
  double average_decay = 0;
  uint64_t seed = 0;
  // Held-out validation after every `validation.every_epochs` epochs (validation.h); the dataset
  // is resolved against data_dir. It does not affect training, so a checkpoint may be resumed
  // with different validation settings.
  ValidationOptions validation;

  void validate() const;  // throws cotreg::Error naming the field
};

// Parses a training config (JSON, docs/training.md); unknown keys are errors. `what` names the
// file in messages. "model" is a CotregConfig JSON (pipeline/model/config_json.h).
TrainConfig train_config_from_json(const nlohmann::json& j, const std::string& what);
nlohmann::json train_config_to_json(const TrainConfig& c);
TrainConfig train_config_read(const std::string& path);

// One item of the training set.
struct TrainItem {
  bool generated = false;
  std::string source, target;  // posed pair: cloud paths
  Transform T = Transform::Identity();
  std::string scan;            // generated: the scan path
  int crop_index = 0;
  double scale = 1;            // TrainConfig::scales of its source (clouds and T's translation)
  std::string origin;          // the entry of datasets, pair_lists or scans it came from
  // Set by train_items when the file-name form of name() collides with another item's: the paths
  // relative to data_dir (plus " #k" for a repeated pair). Empty: name() is the file-name form.
  std::string label;
  // "SRC.ply->TGT.ply" or "SCAN.ply#cropK" (file names only), or the label when set: it seeds the
  // item's draws and is the train log's pair.
  std::string name() const;
};
// Resolves datasets, pair lists and scans into items (files are checked to exist). A dataset or
// pair list without pairs is an error naming it ("no training items").
std::vector<TrainItem> train_items(const TrainConfig& c);
// One line per config entry, in config order: "  ENTRY: N posed pairs" or "N crops per epoch",
// with ", scale S" when scaled; then the share drawn per epoch. Printed by `cotreg train`.
std::string train_items_summary(const TrainConfig& c, const std::vector<TrainItem>& items);

struct TrainSample {
  PointsF source, target;  // voxelised at the model's first voxel, capped, augmented
  Transform T = Transform::Identity();
  std::string name;
};
// Deterministic in (config, item, epoch). Reads clouds through a small cache.
TrainSample train_sample_make(const TrainConfig& c, const TrainItem& item, int64_t epoch);

// The optimiser steps of a run over n_items items: per_epoch = max_pairs_per_epoch of them (all
// when 0) drawn each epoch, steps_per_epoch = per_epoch / accumulate (the remainder of an epoch's
// order is left out). Throws cotreg::Error when there is no item or accumulate > per_epoch (a step
// would then take some items twice and others once).
struct TrainSchedule {
  int64_t per_epoch = 0, steps_per_epoch = 0, total_steps = 0;
};
TrainSchedule train_schedule(const TrainConfig& c, int64_t n_items);

// The items of an epoch, in the order it trains them: a Fisher-Yates shuffle of 0..n_items-1
// seeded by (config seed, epoch), its first per_epoch entries (max_pairs_per_epoch).
std::vector<int64_t> train_epoch_order(const TrainConfig& c, int64_t n_items, int64_t epoch, int64_t per_epoch);

// Every file train_run writes into its out_dir (each atomically), in one place. A run that does
// not resume (--fresh, or a folder without a checkpoint) first removes those present, so no file
// of the run it replaces stays beside its own.
struct TrainOutputFiles {
  std::string config;          // config.json: the resolved config
  std::string checkpoint;      // checkpoint.bin
  std::string model;           // model.bin (the averaged weights with average_decay)
  std::string model_last;      // model_last.bin: the last iterate, with average_decay only
  std::string log;             // train_log.csv
  std::string curves;          // train_curves.png
  std::string validation_csv;  // validation.csv, with validation only
  std::string validation_png;  // validation.png, with validation only
  std::vector<std::string> all() const;
};
TrainOutputFiles train_output_files(const std::string& out_dir);

struct TrainRunOptions {
  std::string out_dir;     // receives checkpoint.bin, model.bin, train_log.csv, train_curves.png,
                           // config.json, validation.csv + validation.png (when validation is on)
  bool resume = false;     // continue from out_dir/checkpoint.bin
  // Start over in an out_dir that holds a checkpoint, replacing its run (every file of
  // TrainOutputFiles the folder holds is removed first).
  // Without resume or fresh such a folder is refused before anything is written: a forgotten
  // --resume would otherwise drop the old run's log at once and its checkpoint at the first save.
  bool fresh = false;
  int64_t max_steps = -1;  // stop after this many optimiser steps in total (-1: all epochs)
  bool progress = true;    // progress line with loss parts and ETA on stderr
  // Called with each file's path right after the run wrote it (atomically). Tests throw from it
  // to stop a run between two writes, as a kill would (Trainer.AKillBetweenAnyTwoFileWrites...).
  std::function<void(const std::string& path)> after_write;
};

struct TrainStepLog {
  int64_t step = 0, epoch = 0;
  double lr = 0;
  CotregLossParts loss;
  double grad_norm = 0;
  double seconds = 0;
  std::string pair;
};

struct TrainValidationLog {
  int64_t step = 0, epoch = 0;  // after `step` optimiser steps, `epoch` epochs done
  ValidationResult result;
};

struct TrainResult {
  int64_t steps = 0;       // optimiser steps completed in total (including resumed ones)
  int64_t epochs_done = 0;
  std::vector<TrainStepLog> log;  // the steps run in this call
  std::vector<TrainValidationLog> validation;  // the validations run in this call
  std::string checkpoint, model_file;
  std::string model_last_file;  // with average_decay > 0: the last iterate (model_file holds the average)
  double seconds = 0;
};

TrainResult train_run(const TrainConfig& c, const TrainRunOptions& opts);

// validation.png: mean IR, FMR, the RMSE success fraction and the official RR of each validation
// against its step. Every fraction is over all the validation's pairs, an errored pair a failure
// (as the IR and FMR of validation.csv are).
PlotSpec validation_plot_spec(const std::vector<TrainValidationLog>& all);

}  // namespace cotreg
