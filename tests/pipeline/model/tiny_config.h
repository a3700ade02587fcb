// The model tests' small configuration: the whole model runs in about a second per step.
#pragma once

#include "pipeline/model/cotreg.h"

namespace cotreg::test {

// 15 cm points, 3 stages (superpoints at 60 cm: a few hundred per cloud), short OT loops.
inline CotregConfig tiny_cotreg_config() {
  CotregConfig c = CotregConfig::cpu_small();
  c.backbone.first_feats = 16;
  c.backbone.bottleneck = 32;
  c.backbone.pyramid.num_stages = 3;
  c.backbone.pyramid.neighbor_limits = {24, 24, 24};
  c.backbone.pyramid.first_voxel = 0.15;
  c.overlap_radius = c.pos_radius = 0.2;
  c.neg_radius = 0.6;
  c.patch_k = 16;
  c.train_coarse_samples = 16;
  c.coarse_ot.n_outer = 5;
  c.fine_ot.n_outer = 3;
  c.fine_ot.n_inner = 40;
  return c;
}

}  // namespace cotreg::test
