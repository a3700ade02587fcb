// Reference dumps (e.g. from PyTorch) for parity tests: load named tensors from a text file and
// compare a tensor (forward output or gradient) against one.
//
// File format (tests/fixtures/gen_torch_*.py writes it): per tensor, one header line
// "<name> <ndim> <d0> ... <d{ndim-1}>" then one line with the numel values (%.9g).
// Lines starting with '#' are comments.
#pragma once

#include <map>
#include <string>

#include "autograd/tensor.h"

namespace cotreg::ag {

using Reference = std::map<std::string, TensorD>;

// Throws naming the file and line for a malformed header, a short value line or a duplicate.
Reference reference_load(const std::string& path);
// The tensor `name`, or throws naming the file's available tensors.
const TensorD& reference_get(const Reference& ref, const std::string& name);

struct CompareResult {
  bool ok = true;
  double max_abs_err = 0.0;
  double max_rel_err = 0.0;   // |a - e| / max(|e|, scale) with scale = max |e| * 1e-3
  std::string report;         // shape mismatch, or the worst element
};

// Elementwise |a - e| <= atol + rtol * max|e| (rtol relative to the tensor's scale, so tiny
// entries of a large tensor do not dominate).
template <typename T>
CompareResult compare_to_reference(const TensorT<T>& actual, const TensorD& expected, double rtol, double atol = 0.0);

}  // namespace cotreg::ag
