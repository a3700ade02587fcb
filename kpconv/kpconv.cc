#include "kpconv/kpconv.h"

#include <cmath>
#include <memory>
#include <vector>

#include "kpconv/kpconv_op.h"

namespace cotreg {

void KpconvOptions::validate() const {
  COTREG_CHECK(sigma > 0 && std::isfinite(sigma), "kpconv: sigma must be > 0, got " << sigma);
}

template <typename T>
ag::TensorT<T> kpconv(ag::Tape& tape, const ag::TensorT<T>& feats, const ag::TensorT<T>& weights,
                      const ag::TensorT<T>& queries, const ag::TensorT<T>& supports,
                      const NeighborTable& neighbors, const ag::TensorT<T>& kernel_points,
                      const KpconvOptions& options) {
  options.validate();
  for (const auto* t : {&feats, &weights, &queries, &supports, &kernel_points})
    ag::check_contiguous(*t, "kpconv");
  COTREG_CHECK(feats.ndim() == 2, "kpconv: feats must be (M, Cin), got " << ag::shape_str(feats.shape));
  COTREG_CHECK(weights.ndim() == 3, "kpconv: weights must be (K, Cin, Cout), got " << ag::shape_str(weights.shape));
  COTREG_CHECK(queries.ndim() == 2 && queries.dim(1) == 3, "kpconv: queries must be (N, 3), got " << ag::shape_str(queries.shape));
  COTREG_CHECK(supports.ndim() == 2 && supports.dim(1) == 3, "kpconv: supports must be (M, 3), got " << ag::shape_str(supports.shape));
  COTREG_CHECK(kernel_points.ndim() == 2 && kernel_points.dim(1) == 3,
               "kpconv: kernel_points must be (K, 3), got " << ag::shape_str(kernel_points.shape));
  const int64_t M = supports.dim(0), N = queries.dim(0), K = kernel_points.dim(0);
  const int64_t Cin = feats.dim(1), Cout = weights.dim(2);
  COTREG_CHECK(feats.dim(0) == M, "kpconv: feats has " << feats.dim(0) << " rows for " << M << " supports");
  COTREG_CHECK(weights.dim(0) == K && weights.dim(1) == Cin,
               "kpconv: weights " << ag::shape_str(weights.shape) << " do not match K=" << K << ", Cin=" << Cin);
  COTREG_CHECK(neighbors.index && neighbors.rows() == N && neighbors.num_supports == M,
               "kpconv: neighbour table (" << neighbors.rows() << " rows, shadow " << neighbors.num_supports
                                           << ") does not match " << N << " queries and " << M << " supports");
  ag::check_finite(feats, "kpconv");
  ag::check_finite(weights, "kpconv");

  KpconvGeometry<T> g;
  g.queries = queries.data(), g.supports = supports.data(), g.neighbors = neighbors.data();
  g.kernel_points = kernel_points.data();
  g.N = N, g.M = M, g.H = neighbors.cols(), g.K = K;
  g.sigma = T(options.sigma);
  g.normalize = options.normalize;
  g.validate();

  ag::TensorT<T> out = ag::TensorT<T>::empty({N, Cout});
  auto scale = std::make_shared<std::vector<T>>(N);
  kpconv_forward(out.data(), scale->data(), g, feats.data(), weights.data(), Cin, Cout);

  tape.record("kpconv", {feats, weights, queries, supports}, out,
              [feats, weights, queries, supports, kernel_points, neighbors, scale, out, g, Cin,
               Cout]() mutable {
                // Pointers of g stay valid: the closure holds every tensor and the table.
                kpconv_backward(feats.requires_grad() ? feats.grad_data() : static_cast<T*>(nullptr),
                                weights.requires_grad() ? weights.grad_data() : nullptr,
                                queries.requires_grad() ? queries.grad_data() : nullptr,
                                supports.requires_grad() ? supports.grad_data() : nullptr,
                                out.grad_data(), scale->data(), g, feats.data(),
                                weights.data(), Cin, Cout);
              });
  return out;
}

template ag::TensorT<float> kpconv<float>(ag::Tape&, const ag::TensorT<float>&, const ag::TensorT<float>&,
                                          const ag::TensorT<float>&, const ag::TensorT<float>&,
                                          const NeighborTable&, const ag::TensorT<float>&, const KpconvOptions&);
template ag::TensorT<double> kpconv<double>(ag::Tape&, const ag::TensorT<double>&, const ag::TensorT<double>&,
                                            const ag::TensorT<double>&, const ag::TensorT<double>&,
                                            const NeighborTable&, const ag::TensorT<double>&, const KpconvOptions&);

}  // namespace cotreg
