// Validation during training (`cotreg train`, "validation" in the training config): after every
// `every_epochs` epochs the current weights register each pair of a held-out dataset (by default
// the 3DMatch pairs of ../shared/data/3dmatch/pairs.txt, which are never trained on) exactly as
// `cotreg register --model` would (register_learned: no ground truth is used), and the ground
// truth then scores the result: IR@10cm, FMR (IR > 5 %), RR (official 3DMatch recall where
// gt.info exists) and the RMSE < 0.2 m success count. Validation never draws from the training
// random streams, so it does not change the training trajectory (or bit-identical resume).
#pragma once

#include <string>
#include <vector>

#include "pipeline/io/datasets.h"
#include "pipeline/model/cotreg.h"
#include "pipeline/model/register_learned.h"

namespace cotreg {

struct ValidationOptions {
  std::string dataset;   // dataset folder or pair list (pipeline/io/datasets.h); empty = no validation
  int every_epochs = 1;  // validate after every N-th epoch (and after the last step)
  int max_pairs = 0;     // first N pairs only, 0 = all
  LearnedRegisterOptions reg;  // #samples and estimator (default: all correspondences, RANSAC 50k, 5 cm)
  void validate() const;       // throws cotreg::Error naming the field
  bool enabled() const { return !dataset.empty(); }
};

struct ValidationPair {
  std::string name;
  bool ok = false;             // the estimator returned a pose
  double inlier_ratio = 0;     // putative correspondences within 10 cm under the GT
  double rmse_m = 0, rre_deg = 0, rte_m = 0;
  bool success_rmse = false;   // RMSE < 0.2 m
  bool has_info = false, success_rr = false;
  int correspondences = 0;
  std::string error;           // a pair that could not be processed (read error, ...)
};

struct ValidationResult {
  std::vector<ValidationPair> pairs;
  int evaluated = 0, errors = 0;
  double mean_ir = 0;  // over evaluated and errored pairs (an error counts IR 0)
  double fmr =
      0;  // fraction of the pairs (errored ones too) with IR > 0.05 (scene-averaged when 3DMatch)
  int success_rmse = 0;        // pairs with RMSE < 0.2 m
  double rr_official = -1;     // official 3DMatch recall (-1: no pair with gt.info)
  int rr_counted = 0, rr_succeeded = 0;
  double seconds = 0;
};

// The validation dataset of `opts`, cut to its first max_pairs pairs. Throws cotreg::Error naming
// the dataset when it cannot be opened, has no pairs or a pair without ground truth: train_run
// calls it before training, so a wrong validation set stops the run before its first step.
Dataset validation_dataset_open(const ValidationOptions& opts);

// Every pair of the dataset must carry ground truth (else cotreg::Error naming it).
ValidationResult train_validate(const CotregModel& model, const ValidationOptions& opts);

}  // namespace cotreg
