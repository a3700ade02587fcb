// Optimisers over a NamedParams list (float). Gradients accumulate in the parameters' slots
// across backward() calls (gradient accumulation); step() reads them, zero_grad() clears them.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "nn/params.h"

namespace cotreg::nn {

struct AdamOptions {
  double lr = 5e-4;            // the paper's learning rate
  double beta1 = 0.9;
  double beta2 = 0.999;
  double eps = 1e-8;
  double weight_decay = 0.0;   // L2 added to the gradient (torch.optim.Adam), or decoupled (AdamW)
  bool decoupled_weight_decay = false;
  void validate() const;
};

struct SgdOptions {
  double lr = 1e-2;
  double momentum = 0.0;
  double weight_decay = 0.0;
  bool nesterov = false;
  void validate() const;
};

enum class OptimizerKind { kAdam, kSgd };

// Optimiser state: one moment buffer per parameter (two for Adam), in the params' order.
struct Optimizer {
  OptimizerKind kind = OptimizerKind::kAdam;
  AdamOptions adam;
  SgdOptions sgd;
  NamedParams params;
  int64_t step = 0;                       // completed steps (Adam bias correction uses step + 1)
  std::vector<std::vector<float>> m, v;   // Adam: first/second moments; SGD: m = momentum buffer
};

Optimizer adam_create(const NamedParams& params, const AdamOptions& options);
Optimizer sgd_create(const NamedParams& params, const SgdOptions& options);

// One update with learning rate `lr` (pass the decayed value; < 0 means the options' lr; NaN or
// inf throws cotreg::Error).
// Parameters without a gradient are skipped. Runs outside any tape.
void optimizer_step(Optimizer& opt, double lr = -1.0);
void optimizer_zero_grad(Optimizer& opt);
// Multiply every gradient by s (e.g. 1 / k after accumulating k micro-batches).
void scale_grads(NamedParams& params, float s);

// Exponential decay: lr_epoch = lr0 * gamma^epoch (the paper: gamma = 0.99 per epoch).
double exponential_lr(double lr0, double gamma, int64_t epoch);

// Rescales all gradients so their global L2 norm is at most max_norm; returns the norm before
// clipping (torch.nn.utils.clip_grad_norm_). A non-finite norm throws, naming the parameter.
double clip_grad_norm(NamedParams& params, double max_norm);

}  // namespace cotreg::nn
