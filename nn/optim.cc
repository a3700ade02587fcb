#include "nn/optim.h"

#include <cmath>

namespace cotreg::nn {

void AdamOptions::validate() const {
  COTREG_CHECK(std::isfinite(lr) && lr > 0, "AdamOptions: lr must be finite and > 0, got " << lr);
  COTREG_CHECK(beta1 >= 0 && beta1 < 1 && beta2 >= 0 && beta2 < 1, "AdamOptions: betas must be in [0, 1)");
  COTREG_CHECK(eps > 0, "AdamOptions: eps must be > 0");
  COTREG_CHECK(weight_decay >= 0, "AdamOptions: weight_decay must be >= 0");
}

void SgdOptions::validate() const {
  COTREG_CHECK(std::isfinite(lr) && lr > 0, "SgdOptions: lr must be finite and > 0, got " << lr);
  COTREG_CHECK(momentum >= 0 && momentum < 1, "SgdOptions: momentum must be in [0, 1)");
  COTREG_CHECK(weight_decay >= 0, "SgdOptions: weight_decay must be >= 0");
  COTREG_CHECK(!nesterov || momentum > 0, "SgdOptions: nesterov needs momentum > 0");
}

namespace {
Optimizer create(const NamedParams& params, OptimizerKind kind) {
  Optimizer o;
  o.kind = kind;
  o.params = params;
  for (const auto& t : params.tensors) {
    COTREG_CHECK(t.requires_grad(), "optimizer: parameter '" << t.name() << "' does not require grad");
    o.m.emplace_back(t.numel(), 0.f);
    if (kind == OptimizerKind::kAdam) o.v.emplace_back(t.numel(), 0.f);
  }
  return o;
}
}  // namespace

Optimizer adam_create(const NamedParams& params, const AdamOptions& options) {
  options.validate();
  Optimizer o = create(params, OptimizerKind::kAdam);
  o.adam = options;
  return o;
}

Optimizer sgd_create(const NamedParams& params, const SgdOptions& options) {
  options.validate();
  Optimizer o = create(params, OptimizerKind::kSgd);
  o.sgd = options;
  return o;
}

void optimizer_step(Optimizer& o, double lr) {
  // A NaN or inf lr would turn every parameter with a gradient into NaN / inf (0 is a no-op on
  // the weights, kept: an exponential decay may underflow to it).
  COTREG_CHECK(std::isfinite(lr),
               "optimizer_step: lr must be finite (or < 0 for the options' lr), got " << lr);
  const bool adam = o.kind == OptimizerKind::kAdam;
  if (lr < 0) lr = adam ? o.adam.lr : o.sgd.lr;
  const int64_t t = o.step + 1;
  const double bc1 = 1.0 - std::pow(o.adam.beta1, static_cast<double>(t));
  const double bc2 = 1.0 - std::pow(o.adam.beta2, static_cast<double>(t));
  for (size_t k = 0; k < o.params.size(); ++k) {
    ag::Tensor& p = o.params.tensors[k];
    if (!p.has_grad()) continue;
    float* w = p.data();
    const float* g = p.grad_data();
    float* m = o.m[k].data();
    const int64_t n = p.numel();
    if (adam) {
      const AdamOptions& a = o.adam;
      float* v = o.v[k].data();
      for (int64_t i = 0; i < n; ++i) {
        double gi = g[i];
        if (a.weight_decay > 0 && !a.decoupled_weight_decay) gi += a.weight_decay * w[i];
        m[i] = static_cast<float>(a.beta1 * m[i] + (1 - a.beta1) * gi);
        v[i] = static_cast<float>(a.beta2 * v[i] + (1 - a.beta2) * gi * gi);
        double upd = lr * (m[i] / bc1) / (std::sqrt(v[i] / bc2) + a.eps);
        if (a.weight_decay > 0 && a.decoupled_weight_decay) upd += lr * a.weight_decay * w[i];
        w[i] = static_cast<float>(w[i] - upd);
      }
    } else {
      const SgdOptions& s = o.sgd;
      for (int64_t i = 0; i < n; ++i) {
        double gi = g[i] + s.weight_decay * w[i];
        if (s.momentum > 0) {
          m[i] = static_cast<float>(o.step == 0 ? gi : s.momentum * m[i] + gi);  // torch: buf = g on first step
          gi = s.nesterov ? gi + s.momentum * m[i] : m[i];
        }
        w[i] = static_cast<float>(w[i] - lr * gi);
      }
    }
  }
  ++o.step;
}

void optimizer_zero_grad(Optimizer& o) { o.params.zero_grad(); }

void scale_grads(NamedParams& params, float s) {
  for (auto& t : params.tensors) {
    if (!t.has_grad()) continue;
    float* g = t.grad_data();
    for (int64_t i = 0; i < t.numel(); ++i) g[i] *= s;
  }
}

double exponential_lr(double lr0, double gamma, int64_t epoch) {
  COTREG_CHECK(lr0 > 0 && gamma > 0 && epoch >= 0, "exponential_lr: needs lr0 > 0, gamma > 0, epoch >= 0");
  return lr0 * std::pow(gamma, static_cast<double>(epoch));
}

double clip_grad_norm(NamedParams& params, double max_norm) {
  COTREG_CHECK(max_norm > 0, "clip_grad_norm: max_norm must be > 0");
  double sq = 0;
  for (auto& t : params.tensors) {
    if (!t.has_grad()) continue;
    const float* g = t.grad_data();
    double s = 0;
    for (int64_t i = 0; i < t.numel(); ++i) s += static_cast<double>(g[i]) * g[i];
    COTREG_CHECK(std::isfinite(s), "clip_grad_norm: non-finite gradient in parameter '" << t.name() << "'");
    sq += s;
  }
  const double norm = std::sqrt(sq);
  if (norm > max_norm) scale_grads(params, static_cast<float>(max_norm / (norm + 1e-6)));
  return norm;
}

}  // namespace cotreg::nn
