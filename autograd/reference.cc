#include "autograd/reference.h"

#include <cmath>
#include <fstream>
#include <sstream>

namespace cotreg::ag {

Reference reference_load(const std::string& path) {
  std::ifstream f(path);
  COTREG_CHECK(f.good(), "reference_load: cannot open '" << path << "'");
  Reference ref;
  std::string line;
  int lineno = 0;
  while (std::getline(f, line)) {
    ++lineno;
    if (line.empty() || line[0] == '#') continue;
    std::istringstream hs(line);
    std::string name;
    int nd = -1;
    hs >> name >> nd;
    COTREG_CHECK(!hs.fail() && nd >= 0 && nd <= kMaxDims, "reference_load: " << path << ":" << lineno << ": bad header '" << line << "'");
    Shape shape(nd);
    for (int i = 0; i < nd; ++i) hs >> shape[i];
    COTREG_CHECK(!hs.fail(), "reference_load: " << path << ":" << lineno << ": bad shape in '" << line << "'");
    std::string values;
    COTREG_CHECK(std::getline(f, values), "reference_load: " << path << ": no values for '" << name << "'");
    ++lineno;
    std::istringstream vs(values);
    TensorD t = TensorD::empty(shape);
    for (int64_t i = 0; i < t.numel(); ++i) {
      std::string tok;
      vs >> tok;
      COTREG_CHECK(!vs.fail(), "reference_load: " << path << ":" << lineno << ": '" << name << "' has fewer than " << t.numel() << " values");
      t.data()[i] = std::stod(tok);  // accepts nan/inf spellings
    }
    COTREG_CHECK(ref.emplace(name, t).second, "reference_load: " << path << ": duplicate tensor '" << name << "'");
  }
  return ref;
}

const TensorD& reference_get(const Reference& ref, const std::string& name) {
  auto it = ref.find(name);
  if (it == ref.end()) {
    std::ostringstream os;
    for (const auto& kv : ref) os << " " << kv.first;
    COTREG_CHECK(false, "reference: no tensor '" << name << "'; available:" << os.str());
  }
  return it->second;
}

template <typename T>
CompareResult compare_to_reference(const TensorT<T>& actual, const TensorD& expected, double rtol, double atol) {
  CompareResult r;
  if (actual.shape != expected.shape) {
    r.ok = false;
    r.report = "shape " + shape_str(actual.shape) + " vs reference " + shape_str(expected.shape);
    return r;
  }
  check_contiguous(actual, "compare_to_reference");
  double scale = 0;
  for (int64_t i = 0; i < expected.numel(); ++i) scale = std::max(scale, std::abs(expected.data()[i]));
  int64_t worst = -1;
  double worst_excess = -1;
  for (int64_t i = 0; i < expected.numel(); ++i) {
    const double a = static_cast<double>(actual.data()[i]), e = expected.data()[i];
    const double err = std::abs(a - e);
    r.max_abs_err = std::max(r.max_abs_err, err);
    r.max_rel_err = std::max(r.max_rel_err, err / std::max(std::abs(e), 1e-3 * scale + 1e-30));
    const double excess = err - (atol + rtol * scale);
    if (!(excess <= 0) || std::isnan(a)) r.ok = false;
    if (excess > worst_excess || std::isnan(a)) {
      worst_excess = excess;
      worst = i;
    }
  }
  std::ostringstream os;
  os << "max abs err " << r.max_abs_err << " (scale " << scale << ", max rel " << r.max_rel_err << ")";
  if (worst >= 0) os << "; worst at flat index " << worst << ": " << actual.data()[worst] << " vs " << expected.data()[worst];
  r.report = os.str();
  return r;
}

template CompareResult compare_to_reference<float>(const TensorT<float>&, const TensorD&, double, double);
template CompareResult compare_to_reference<double>(const TensorT<double>&, const TensorD&, double, double);

}  // namespace cotreg::ag
