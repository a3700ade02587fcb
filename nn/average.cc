#include "nn/average.h"

#include <algorithm>

namespace cotreg::nn {

ParamAverage param_average_create(const NamedParams& params, double decay) {
  COTREG_CHECK(decay > 0 && decay < 1, "param_average: decay must be in (0, 1), got " << decay);
  ParamAverage a;
  a.decay = decay;
  a.params = params;
  for (const auto& t : params.tensors) {
    ag::check_contiguous(t, "param_average_create");
    a.values.emplace_back(t.data(), t.data() + t.numel());
  }
  return a;
}

void param_average_update(ParamAverage& a) {
  const float w_new = static_cast<float>(1.0 - a.decay);
  for (size_t k = 0; k < a.params.size(); ++k) {
    const float* w = a.params.tensors[k].data();
    float* v = a.values[k].data();
    const int64_t n = static_cast<int64_t>(a.values[k].size());
    for (int64_t i = 0; i < n; ++i) v[i] += w_new * (w[i] - v[i]);
  }
  ++a.updates;
}

void param_average_swap(ParamAverage& a) {
  for (size_t k = 0; k < a.params.size(); ++k) {
    float* w = a.params.tensors[k].data();
    std::swap_ranges(a.values[k].begin(), a.values[k].end(), w);
  }
}

}  // namespace cotreg::nn
