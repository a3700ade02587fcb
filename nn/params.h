// Named parameter lists: what optimisers update and checkpoints save.
#pragma once

#include <string>
#include <vector>

#include "autograd/tensor.h"

namespace cotreg::nn {

template <typename T>
struct NamedParamsT {
  std::vector<std::string> names;
  std::vector<ag::TensorT<T>> tensors;  // handles: share values and gradients with the layers

  // Adds a parameter; names must be unique ("encoder.0.weight").
  void add(const std::string& name, const ag::TensorT<T>& t) {
    for (const auto& n : names) COTREG_CHECK(n != name, "params: duplicate parameter name '" << name << "'");
    names.push_back(name);
    tensors.push_back(t);
    tensors.back().set_name(name);
  }
  size_t size() const { return tensors.size(); }
  int64_t numel() const {
    int64_t n = 0;
    for (const auto& t : tensors) n += t.numel();
    return n;
  }
  void zero_grad() {
    for (auto& t : tensors) t.zero_grad();
  }
};
using NamedParams = NamedParamsT<float>;

}  // namespace cotreg::nn
