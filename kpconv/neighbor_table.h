// A fixed-width neighbour table shared by the pyramid and the ops that read it.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>

namespace cotreg {

// (N, H) int32, row-major; row q lists support indices (nearest first), padded with the shadow
// index num_supports. Same type as pipeline's IndexMatrix.
using NeighborIndex = Eigen::Matrix<int32_t, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct NeighborTable {
  std::shared_ptr<const NeighborIndex> index;  // shared: ops keep it alive for their backward
  int64_t num_supports = 0;                    // M = the shadow index

  int64_t rows() const { return index ? index->rows() : 0; }
  int64_t cols() const { return index ? index->cols() : 0; }
  const int32_t* data() const { return index ? index->data() : nullptr; }
  // Number of real (non-shadow) entries in row q.
  int64_t row_count(int64_t q) const {
    int64_t n = 0;
    for (int64_t h = 0; h < cols(); ++h) n += (*index)(q, h) < num_supports;
    return n;
  }
};

}  // namespace cotreg
