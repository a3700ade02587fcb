#include "autograd/gradcheck.h"

#include <cmath>
#include <sstream>

namespace cotreg::ag {

void GradcheckOptions::validate() const {
  COTREG_CHECK(eps > 0 && std::isfinite(eps), "gradcheck: eps must be > 0, got " << eps);
  COTREG_CHECK(atol >= 0 && rtol >= 0, "gradcheck: tolerances must be >= 0");
  COTREG_CHECK(kink_tol > 0, "gradcheck: kink_tol must be > 0");
  COTREG_CHECK(max_per_input == -1 || max_per_input > 0, "gradcheck: max_per_input must be -1 or > 0");
}

namespace {
double contract(const TensorD& y, const TensorD& w) {
  double s = 0;
  for (int64_t i = 0; i < y.numel(); ++i) s += y.data()[i] * w.data()[i];
  return s;
}
}  // namespace

GradcheckResult gradcheck(const GradFn& f, std::vector<TensorD> inputs, const GradcheckOptions& opt) {
  opt.validate();
  COTREG_CHECK(!inputs.empty(), "gradcheck: no inputs");
  bool any = false;
  for (const auto& x : inputs) any = any || x.requires_grad();
  for (auto& x : inputs) {
    check_contiguous(x, "gradcheck");
    x.zero_grad();
    if (!any) x.set_requires_grad(true);
  }

  // Analytic pass.
  Tape tape;
  TensorD y = f(tape, inputs);
  const TensorD w = TensorD::uniform(y.shape, opt.seed, 0.5, 1.5);
  COTREG_CHECK(y.requires_grad(), "gradcheck: the function output does not depend on any checked input");
  backward(tape, y, w);

  auto loss = [&]() {
    Tape t;
    NoGradGuard ng(t);
    TensorD yy = f(t, inputs);
    check_same_shape(yy, y, "gradcheck: output shape changed between calls");
    return contract(yy, w);
  };

  GradcheckResult r;
  std::ostringstream rep;
  int failures = 0;
  const double h = opt.eps;
  for (size_t k = 0; k < inputs.size(); ++k) {
    TensorD& x = inputs[k];
    if (!x.requires_grad()) continue;
    const std::vector<double> analytic = x.grad().to_vector();
    const int64_t n = x.numel();
    const int64_t step = opt.max_per_input > 0 && n > opt.max_per_input ? (n + opt.max_per_input - 1) / opt.max_per_input : 1;
    for (int64_t i = 0; i < n; i += step) {
      double& v = x.data()[i];
      const double v0 = v;
      v = v0 + h; const double lp = loss();
      v = v0 - h; const double lm = loss();
      double num;
      if (opt.four_point) {
        v = v0 + 2 * h; const double lp2 = loss();
        v = v0 - 2 * h; const double lm2 = loss();
        num = (-lp2 + 8 * lp - 8 * lm + lm2) / (12 * h);
      } else {
        num = (lp - lm) / (2 * h);
      }
      if (opt.kink_aware) {
        v = v0; const double l0 = loss();
        const double right = (lp - l0) / h, left = (l0 - lm) / h;
        if (std::abs(right - left) > opt.kink_tol * std::max(1.0, std::abs(num))) {
          v = v0;
          ++r.skipped_kinks;
          continue;
        }
      }
      v = v0;
      const double a = analytic[i];
      const double err = std::abs(a - num);
      ++r.checked;
      r.max_abs_err = std::max(r.max_abs_err, err);
      r.max_rel_err = std::max(r.max_rel_err, err / std::max(std::abs(num), 1e-12));
      if (!(err <= opt.atol + opt.rtol * std::abs(num))) {
        r.ok = false;
        if (failures++ < 8)
          rep << "input " << k << (x.name().empty() ? "" : " '" + x.name() + "'") << " shape " << shape_str(x.shape)
              << " flat index " << i << ": analytic " << a << " numeric " << num << " (err " << err << ")\n";
      }
    }
  }
  if (failures > 8) rep << "... " << failures - 8 << " more failures\n";
  rep << "checked " << r.checked << " elements, skipped " << r.skipped_kinks << " kinks, max abs err "
      << r.max_abs_err << ", max rel err " << r.max_rel_err;
  r.report = rep.str();
  return r;
}

}  // namespace cotreg::ag
