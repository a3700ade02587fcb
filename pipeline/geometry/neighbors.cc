#include "pipeline/geometry/neighbors.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <nanoflann.hpp>
#ifdef COTREG_HAVE_OPENMP
#include <omp.h>
#endif

#include "common/check.h"

namespace cotreg {
namespace {

// nanoflann dataset adaptor over a borrowed (n, dim) row-major buffer.
struct BufferAdaptor {
  const float* data;
  std::size_t n;
  int dim;
  std::size_t kdtree_get_point_count() const { return n; }
  float kdtree_get_pt(std::size_t i, std::size_t d) const { return data[i * dim + d]; }
  template <class BBox>
  bool kdtree_get_bbox(BBox&) const { return false; }
};

template <int DIM>
using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, BufferAdaptor>,
                                                 BufferAdaptor, DIM, uint32_t>;

inline bool by_dist_then_index(const std::pair<uint32_t, float>& a, const std::pair<uint32_t, float>& b) {
  return a.second < b.second || (a.second == b.second && a.first < b.first);
}

// A nanoflann result set for radius queries that stores (dist2, index) as one integer key:
// dist2 >= 0, so its float bits order like the value, and key order is (dist2, index) order.
// Sorting 64-bit keys is several times faster than sorting pairs with a two-field comparator
// (the sort was a fifth of FPFH's time on the bunny scans).
struct KeyRadiusResultSet {
  using DistanceType = float;
  using IndexType = uint32_t;
  float radius;
  std::vector<uint64_t>* keys;
  void init() { keys->clear(); }
  std::size_t size() const { return keys->size(); }
  bool full() const { return true; }
  bool addPoint(float dist, uint32_t index) {
    if (dist < radius) keys->push_back(key_of(dist, index));  // strict, as nanoflann's RadiusResultSet
    return true;
  }
  float worstDist() const { return radius; }
  static uint64_t key_of(float dist, uint32_t index) {
    uint32_t bits;
    std::memcpy(&bits, &dist, sizeof bits);
    return (static_cast<uint64_t>(bits) << 32) | index;
  }
};

// nanoflann prunes with worstDist(): it descends into a node when the node's lower bound is <= it
// and offers a leaf point when its dist2 is < it. The lower bound is accumulated in float along
// the path (a few ulps off the point's own dist2), so the two result sets below report a bound
// a little above the distance that decides (the best so far; for AnyResultSet the radius),
// kSlack relative (~800 ulps), and decide themselves in addPoint, exactly: no point that could
// change the answer is pruned, and the slack only costs a few nodes.
constexpr float kSlack = 1e-4f;
inline float slack_above(float dist2) {
  return std::nextafter(dist2 + dist2 * kSlack, std::numeric_limits<float>::infinity());
}

// The nearest (dist2, index) key strictly within radius. Its bound starts at the radius and then
// stays above the best dist2, so points at the same distance still compete: the lower index
// wins, as in radius_query's sorted row (ties are common on voxel grids). It visits a subset of
// radius_query's nodes that holds every point that could beat the best: the same answer.
struct NearestResultSet {
  using DistanceType = float;
  using IndexType = uint32_t;
  float radius;
  uint64_t best = std::numeric_limits<uint64_t>::max();
  float bound = 0;
  void init() {
    best = std::numeric_limits<uint64_t>::max();
    bound = radius;  // as radius_query's: the same nodes are pruned at the radius
  }
  std::size_t size() const { return best != std::numeric_limits<uint64_t>::max() ? 1 : 0; }
  bool full() const { return true; }
  bool addPoint(float dist, uint32_t index) {
    if (dist < radius) {
      const uint64_t key = KeyRadiusResultSet::key_of(dist, index);
      if (key < best) {
        best = key;
        bound = std::min(bound, slack_above(dist));
      }
    }
    return true;
  }
  float worstDist() const { return bound; }
};

// Whether some point is strictly within radius: stops the search at the first one.
struct AnyResultSet {
  using DistanceType = float;
  using IndexType = uint32_t;
  float radius;
  bool found = false;
  void init() { found = false; }
  std::size_t size() const { return found ? 1 : 0; }
  bool full() const { return true; }
  bool addPoint(float dist, uint32_t) {
    if (dist < radius) {
      found = true;
      return false;  // done: nanoflann unwinds the search
    }
    return true;
  }
  float worstDist() const { return slack_above(radius); }
};

// Keeps the max_neighbors smallest keys (0 = all) in `order` and writes them as pairs.
void sort_and_cap(std::vector<uint64_t>* keys, int max_neighbors, std::vector<std::pair<uint32_t, float>>* out,
                  RowOrder order = RowOrder::kSorted) {
  if (max_neighbors > 0 && keys->size() > static_cast<std::size_t>(max_neighbors)) {
    std::nth_element(keys->begin(), keys->begin() + max_neighbors, keys->end());
    keys->resize(max_neighbors);
  }
  if (order == RowOrder::kSorted) std::sort(keys->begin(), keys->end());
  else if (!keys->empty()) std::iter_swap(keys->begin(), std::min_element(keys->begin(), keys->end()));
  out->resize(keys->size());
  for (std::size_t k = 0; k < keys->size(); ++k) {
    const uint64_t key = (*keys)[k];
    const uint32_t bits = static_cast<uint32_t>(key >> 32);
    float dist;
    std::memcpy(&dist, &bits, sizeof dist);
    (*out)[k] = {static_cast<uint32_t>(key & 0xffffffffu), dist};
  }
}

// Same accumulation order as nanoflann's L2_Simple_Adaptor.
inline float dist2_of(const float* a, const float* b, int dim) {
  float r = 0;
  for (int d = 0; d < dim; ++d) {
    const float diff = a[d] - b[d];
    r += diff * diff;
  }
  return r;
}

}  // namespace

struct KdTree::Impl {
  BufferAdaptor adaptor;
  std::unique_ptr<Tree<3>> tree3;
  std::unique_ptr<Tree<-1>> treex;
  // One search with result set rs, on whichever tree was built.
  template <typename ResultSet>
  void find(ResultSet& rs, const float* q, const nanoflann::SearchParams& sp) const {
    if (tree3)
      tree3->findNeighbors(rs, q, sp);
    else
      treex->findNeighbors(rs, q, sp);
  }
};

KdTree::KdTree(PointsCRef supports, int leaf_size) : KdTree(supports.data(), supports.rows(), 3, leaf_size) {
  COTREG_CHECK(supports.outerStride() == 3, "KdTree: supports must be a contiguous (N, 3) row-major array");
}

KdTree::KdTree(const float* data, Eigen::Index n, int dim, int leaf_size)
    : impl_(std::make_unique<Impl>()), data_(data), n_(n), dim_(dim) {
  COTREG_CHECK(dim >= 1, "KdTree: dim must be >= 1, got " << dim);
  COTREG_CHECK(n >= 0 && n < std::numeric_limits<int32_t>::max(), "KdTree: bad point count " << n);
  COTREG_CHECK(n == 0 || data != nullptr, "KdTree: null data");
  COTREG_CHECK(leaf_size >= 1, "KdTree: leaf_size must be >= 1");
  impl_->adaptor = {data, static_cast<std::size_t>(n), dim};
  const nanoflann::KDTreeSingleIndexAdaptorParams params(static_cast<std::size_t>(leaf_size));
  if (n == 0) return;  // empty: every query returns nothing
  if (dim == 3) {
    impl_->tree3 = std::make_unique<Tree<3>>(3, impl_->adaptor, params);
    impl_->tree3->buildIndex();
  } else {
    impl_->treex = std::make_unique<Tree<-1>>(dim, impl_->adaptor, params);
    impl_->treex->buildIndex();
  }
}

KdTree::~KdTree() = default;

void KdTree::radius_query(const float* q, float radius2, int max_neighbors,
                          std::vector<std::pair<uint32_t, float>>* out, RowOrder order) const {
  out->clear();
  if (n_ == 0) return;
  thread_local std::vector<uint64_t> keys;
  KeyRadiusResultSet rs{radius2, &keys};
  rs.init();
  const nanoflann::SearchParams sp(32, 0.0f, false);
  impl_->find(rs, q, sp);
  sort_and_cap(&keys, max_neighbors, out, order);
}

int KdTree::knn_query(const float* q, int k, int32_t* indices, float* dist2) const {
  const int kk = static_cast<int>(std::min<Eigen::Index>(k, n_));
  if (kk <= 0) return 0;
  // Ask for one more than needed when possible: if the (k+1)-th is farther than the k-th, the k
  // nearest are unique and sorting them gives the brute-force twin's (dist2, index) order.
  const int ask = static_cast<int>(std::min<Eigen::Index>(kk + 1, n_));
  thread_local std::vector<uint32_t> idx;
  thread_local std::vector<float> d;
  thread_local std::vector<std::pair<uint32_t, float>> pairs;
  idx.resize(ask);
  d.resize(ask);
  nanoflann::KNNResultSet<float, uint32_t> rs(ask);
  rs.init(idx.data(), d.data());
  impl_->find(rs, q, nanoflann::SearchParams());
  const int found = static_cast<int>(rs.size());
  pairs.resize(found);
  for (int i = 0; i < found; ++i) pairs[i] = {idx[i], d[i]};
  std::sort(pairs.begin(), pairs.end(), by_dist_then_index);
  if (found > kk && pairs[kk].second == pairs[kk - 1].second) {
    // A tie across the k-th place: the search kept an arbitrary k + 1 of the points at that
    // distance. Every point at or below it competes (dist2 < nextafter(d_k) is dist2 <= d_k);
    // sorted by (dist2, index) the lowest indices win, as in the brute-force twin.
    radius_query(q, std::nextafter(pairs[kk - 1].second, std::numeric_limits<float>::infinity()), 0, &pairs);
  }
  const int out_n = std::min(kk, static_cast<int>(pairs.size()));
  for (int i = 0; i < out_n; ++i) {
    indices[i] = static_cast<int32_t>(pairs[i].first);
    dist2[i] = pairs[i].second;
  }
  return out_n;
}

bool KdTree::nearest_within(const float* q, float radius2, uint32_t* index, float* dist2) const {
  if (n_ == 0) return false;
  NearestResultSet rs{radius2};
  rs.init();
  const nanoflann::SearchParams sp(32, 0.0f, false);
  impl_->find(rs, q, sp);
  if (rs.size() == 0) return false;
  const uint32_t bits = static_cast<uint32_t>(rs.best >> 32);
  std::memcpy(dist2, &bits, sizeof *dist2);
  *index = static_cast<uint32_t>(rs.best & 0xffffffffu);
  return true;
}

bool KdTree::any_within(const float* q, float radius2) const {
  if (n_ == 0) return false;
  AnyResultSet rs{radius2};
  rs.init();
  const nanoflann::SearchParams sp(32, 0.0f, false);
  impl_->find(rs, q, sp);
  return rs.found;
}

int RadiusNeighbors::max_count() const {
  int64_t m = 0;
  for (std::size_t q = 0; q + 1 < offsets.size(); ++q) m = std::max(m, offsets[q + 1] - offsets[q]);
  return static_cast<int>(m);
}

namespace {

// Runs query(q, &row) for every q; each thread takes one contiguous range of queries and
// appends to its own buffers, concatenated in thread (= query) order: no per-query allocation,
// and the layout does not depend on the thread count.
// reserve_per_query: expected row length (max_neighbors when capped), so the buffers do not
// grow by reallocation (memmove + page faults were a tenth of FPFH's time).
template <typename QueryFn>
RadiusNeighbors gather_rows(Eigen::Index nq, QueryFn&& query, int reserve_per_query = 0) {
  int nthreads = 1;
#ifdef COTREG_HAVE_OPENMP
  nthreads = omp_get_max_threads();
#endif
  std::vector<std::vector<int32_t>> idx(nthreads);
  std::vector<std::vector<float>> dst(nthreads);
  RadiusNeighbors nb;
  nb.offsets.assign(nq + 1, 0);
#pragma omp parallel num_threads(nthreads)
  {
    int t = 0, nt = 1;
#ifdef COTREG_HAVE_OPENMP
    t = omp_get_thread_num();
    nt = omp_get_num_threads();
#endif
    const Eigen::Index q0 = nq * t / nt, q1 = nq * (t + 1) / nt;
    idx[t].reserve(static_cast<std::size_t>((q1 - q0) * reserve_per_query));
    dst[t].reserve(static_cast<std::size_t>((q1 - q0) * reserve_per_query));
    std::vector<std::pair<uint32_t, float>> row;
    for (Eigen::Index q = q0; q < q1; ++q) {
      query(q, &row);
      nb.offsets[q + 1] = static_cast<int64_t>(row.size());
      for (const auto& [i, d] : row) {
        idx[t].push_back(static_cast<int32_t>(i));
        dst[t].push_back(d);
      }
    }
  }
  for (Eigen::Index q = 0; q < nq; ++q) nb.offsets[q + 1] += nb.offsets[q];
  if (nthreads == 1) {
    nb.indices = std::move(idx[0]);
    nb.dist2 = std::move(dst[0]);
    return nb;
  }
  nb.indices.reserve(nb.offsets[nq]);
  nb.dist2.reserve(nb.offsets[nq]);
  for (int t = 0; t < nthreads; ++t) {
    nb.indices.insert(nb.indices.end(), idx[t].begin(), idx[t].end());
    nb.dist2.insert(nb.dist2.end(), dst[t].begin(), dst[t].end());
  }
  return nb;
}

void check_radius_args(float radius2, int max_neighbors) {
  COTREG_CHECK(radius2 >= 0 && std::isfinite(radius2), "radius_search: radius2 must be finite and >= 0, got " << radius2);
  COTREG_CHECK(max_neighbors >= 0, "radius_search: max_neighbors must be >= 0");
}

}  // namespace

RadiusNeighbors radius_search(const KdTree& tree, PointsCRef queries, float radius2, int max_neighbors,
                              RowOrder order) {
  check_radius_args(radius2, max_neighbors);
  COTREG_CHECK(tree.dim() == 3, "radius_search: tree has dim " << tree.dim() << ", queries are 3-D");
  return gather_rows(queries.rows(), [&](Eigen::Index q, std::vector<std::pair<uint32_t, float>>* row) {
    const float p[3] = {queries(q, 0), queries(q, 1), queries(q, 2)};
    tree.radius_query(p, radius2, max_neighbors, row, order);
  }, max_neighbors);
}

RadiusNeighbors radius_nearest_search(const KdTree& tree, PointsCRef queries, float radius2) {
  check_radius_args(radius2, 1);
  COTREG_CHECK(tree.dim() == 3,
               "radius_nearest_search: tree has dim " << tree.dim() << ", queries are 3-D");
  return gather_rows(
      queries.rows(),
      [&](Eigen::Index q, std::vector<std::pair<uint32_t, float>>* row) {
        const float p[3] = {queries(q, 0), queries(q, 1), queries(q, 2)};
        row->clear();
        uint32_t index;
        float dist2;
        if (tree.nearest_within(p, radius2, &index, &dist2)) row->emplace_back(index, dist2);
      },
      1);
}

std::vector<uint8_t> radius_any_search(const KdTree& tree, PointsCRef queries, float radius2) {
  check_radius_args(radius2, 0);
  COTREG_CHECK(tree.dim() == 3,
               "radius_any_search: tree has dim " << tree.dim() << ", queries are 3-D");
  std::vector<uint8_t> flags(static_cast<std::size_t>(queries.rows()), 0);
#pragma omp parallel for schedule(dynamic, 256)
  for (Eigen::Index q = 0; q < queries.rows(); ++q) {
    const float p[3] = {queries(q, 0), queries(q, 1), queries(q, 2)};
    flags[q] = tree.any_within(p, radius2) ? 1 : 0;
  }
  return flags;
}

RadiusNeighbors radius_search_brute(PointsCRef supports, PointsCRef queries, float radius2, int max_neighbors) {
  check_radius_args(radius2, max_neighbors);
  return gather_rows(queries.rows(), [&](Eigen::Index q, std::vector<std::pair<uint32_t, float>>* row) {
    const float p[3] = {queries(q, 0), queries(q, 1), queries(q, 2)};
    thread_local std::vector<uint64_t> keys;
    keys.clear();
    for (Eigen::Index i = 0; i < supports.rows(); ++i) {
      const float s[3] = {supports(i, 0), supports(i, 1), supports(i, 2)};
      const float d = dist2_of(p, s, 3);
      if (d < radius2) keys.push_back(KeyRadiusResultSet::key_of(d, static_cast<uint32_t>(i)));
    }
    sort_and_cap(&keys, max_neighbors, row);
  });
}

IndexMatrix radius_neighbors_to_padded(const RadiusNeighbors& nb, Eigen::Index num_supports, int max_neighbors) {
  const Eigen::Index nq = static_cast<Eigen::Index>(nb.offsets.size()) - 1;
  const int width = max_neighbors > 0 ? max_neighbors : nb.max_count();
  IndexMatrix out = IndexMatrix::Constant(nq, width, static_cast<int32_t>(num_supports));
  for (Eigen::Index q = 0; q < nq; ++q) {
    const int64_t cnt = std::min<int64_t>(nb.offsets[q + 1] - nb.offsets[q], width);
    for (int64_t j = 0; j < cnt; ++j) out(q, j) = nb.indices[nb.offsets[q] + j];
  }
  return out;
}

IndexMatrix radius_search_padded(const KdTree& tree, PointsCRef queries, float radius2, int max_neighbors) {
  return radius_neighbors_to_padded(radius_search(tree, queries, radius2, max_neighbors), tree.size(), max_neighbors);
}

KnnResult knn_search(const KdTree& tree, const float* queries, Eigen::Index nq, int k) {
  COTREG_CHECK(k >= 1, "knn_search: k must be >= 1, got " << k);
  const int kk = static_cast<int>(std::min<Eigen::Index>(k, tree.size()));
  KnnResult res;
  res.indices.resize(nq, kk);
  res.dist2.resize(nq, kk);
  const int dim = tree.dim();
#pragma omp parallel for schedule(dynamic, 256)
  for (Eigen::Index q = 0; q < nq; ++q) tree.knn_query(queries + q * dim, kk, res.indices.row(q).data(), res.dist2.row(q).data());
  return res;
}

KnnResult knn_search(const KdTree& tree, PointsCRef queries, int k) {
  COTREG_CHECK(tree.dim() == 3, "knn_search: tree has dim " << tree.dim() << ", queries are 3-D");
  COTREG_CHECK(queries.outerStride() == 3, "knn_search: queries must be contiguous (N, 3)");
  return knn_search(tree, queries.data(), queries.rows(), k);
}

KnnResult knn_search_brute(const float* supports, Eigen::Index n, const float* queries, Eigen::Index nq, int dim, int k) {
  COTREG_CHECK(k >= 1 && dim >= 1, "knn_search_brute: k and dim must be >= 1");
  const int kk = static_cast<int>(std::min<Eigen::Index>(k, n));
  KnnResult res;
  res.indices.resize(nq, kk);
  res.dist2.resize(nq, kk);
#pragma omp parallel for schedule(dynamic, 64)
  for (Eigen::Index q = 0; q < nq; ++q) {
    std::vector<std::pair<uint32_t, float>> all(n);
    for (Eigen::Index i = 0; i < n; ++i) all[i] = {static_cast<uint32_t>(i), dist2_of(queries + q * dim, supports + i * dim, dim)};
    std::partial_sort(all.begin(), all.begin() + kk, all.end(), by_dist_then_index);
    for (int j = 0; j < kk; ++j) {
      res.indices(q, j) = static_cast<int32_t>(all[j].first);
      res.dist2(q, j) = all[j].second;
    }
  }
  return res;
}

}  // namespace cotreg
