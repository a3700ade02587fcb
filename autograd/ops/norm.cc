#include "autograd/ops/norm.h"

#include <algorithm>
#include <cmath>

namespace cotreg::ag {

namespace {
template <typename T>
void check_affine(const TensorT<T>& w, const TensorT<T>& b, int64_t C, const char* op) {
  COTREG_CHECK(w.defined() == b.defined(), op << ": give both weight and bias or neither");
  if (!w.defined()) return;
  check_contiguous(w, op);
  check_contiguous(b, op);
  COTREG_CHECK(w.shape == Shape({C}) && b.shape == Shape({C}),
               op << ": weight " << shape_str(w.shape) << " / bias " << shape_str(b.shape) << " must be (" << C << ")");
}
}  // namespace

template <typename T>
TensorT<T> layer_norm(Tape& tape, const TensorT<T>& x, const TensorT<T>& w, const TensorT<T>& b, T eps) {
  check_contiguous(x, "layer_norm");
  check_finite(x, "layer_norm");
  COTREG_CHECK(x.ndim() >= 1 && eps > T(0), "layer_norm: needs >= 1 dim and eps > 0");
  const int64_t C = x.shape.back(), R = x.numel() / std::max<int64_t>(C, 1);
  check_affine(w, b, C, "layer_norm");
  const bool affine = w.defined();
  TensorT<T> out = TensorT<T>::empty(x.shape);
  auto rstd = std::make_shared<std::vector<T>>(R);
  auto mean = std::make_shared<std::vector<T>>(R);
  const T* px = x.data();
  T* po = out.data();
#pragma omp parallel for if (x.numel() > 65536) schedule(static)
  for (int64_t r = 0; r < R; ++r) {
    const T* xr = px + r * C;
    T m = 0, v = 0;
    for (int64_t c = 0; c < C; ++c) m += xr[c];
    m /= C;
    for (int64_t c = 0; c < C; ++c) v += (xr[c] - m) * (xr[c] - m);
    const T s = T(1) / std::sqrt(v / C + eps);
    (*mean)[r] = m;
    (*rstd)[r] = s;
    for (int64_t c = 0; c < C; ++c) {
      const T xh = (xr[c] - m) * s;
      po[r * C + c] = affine ? xh * w.data()[c] + b.data()[c] : xh;
    }
  }
  std::vector<TensorT<T>> inputs{x};
  if (affine) inputs.insert(inputs.end(), {w, b});
  tape.record("layer_norm", inputs, out, [x, w, b, out = out.grad_handle(), mean, rstd, R, C, affine] {
    const T* g = out.grad_data();
    const T* px = x.data();
    if (x.requires_grad()) {
      T* dx = x.grad_data();
#pragma omp parallel for if (x.numel() > 65536) schedule(static)
      for (int64_t r = 0; r < R; ++r) {
        const T m = (*mean)[r], s = (*rstd)[r];
        T mg = 0, mgx = 0;  // mean(dxhat), mean(dxhat * xhat)
        for (int64_t c = 0; c < C; ++c) {
          const T dxh = g[r * C + c] * (affine ? w.data()[c] : T(1));
          mg += dxh;
          mgx += dxh * (px[r * C + c] - m) * s;
        }
        mg /= C;
        mgx /= C;
        for (int64_t c = 0; c < C; ++c) {
          const T dxh = g[r * C + c] * (affine ? w.data()[c] : T(1));
          dx[r * C + c] += s * (dxh - mg - (px[r * C + c] - m) * s * mgx);
        }
      }
    }
    if (affine && (w.requires_grad() || b.requires_grad())) {
      T* dw = w.requires_grad() ? w.grad_data() : nullptr;
      T* db = b.requires_grad() ? b.grad_data() : nullptr;
      for (int64_t r = 0; r < R; ++r)
        for (int64_t c = 0; c < C; ++c) {
          if (dw) dw[c] += g[r * C + c] * (px[r * C + c] - (*mean)[r]) * (*rstd)[r];
          if (db) db[c] += g[r * C + c];
        }
    }
  });
  return out;
}

namespace {
// Instance norm (one channel per group: the KPConv blocks' norm, CoFiNet's, and the attention's)
// in chunks of kNormChunk = 16 channels (one 64-byte line of floats): a chunk is swept row by row
// over the N points. Each channel's sums still run over the points in order, exactly as the
// channel-by-channel loop adds them, so results (bit for bit in the Release build, docs/
// benchmarks.md "group_norm") and thread-count independence are unchanged
// (Norm.GroupNormRowSweepsMatchTheGroupByGroupLoopsAndIgnoreThreads); but each sweep reads whole cache lines
// instead of one channel of every row per pass, and the 16 sums are independent lanes (one vector
// register) instead of one chain of dependent adds. W = 16: a full chunk, the width a constant;
// W = 0: the last chunk when C is not a multiple of 16 (width w_rt). Wider groups keep the
// group-by-group loops: their unrolled chunk form contracts a * b + c into FMAs differently
// (1-ulp changes; docs/benchmarks.md, "group_norm").
constexpr int64_t kNormChunk = 16;

// Forward of one chunk: x, y at (batch, point 0, the chunk's first channel); pw, pb: the chunk's
// weights or null; writes each channel's mean and 1 / std.
template <int W, typename T>
void instance_norm_chunk(const T* x, T* y, int64_t N, int64_t C, int64_t w_rt, T eps, const T* pw, const T* pb,
                         T* mean, T* rstd) {
  const int64_t w = W ? W : w_rt;
  T m[kNormChunk] = {}, v[kNormChunk] = {}, sd[kNormChunk];
  for (int64_t n = 0; n < N; ++n)
    for (int64_t c = 0; c < w; ++c) m[c] += x[n * C + c];
  for (int64_t c = 0; c < w; ++c) m[c] /= N;
  for (int64_t n = 0; n < N; ++n)
    for (int64_t c = 0; c < w; ++c) v[c] += (x[n * C + c] - m[c]) * (x[n * C + c] - m[c]);
  for (int64_t c = 0; c < w; ++c) {
    sd[c] = T(1) / std::sqrt(v[c] / N + eps);
    mean[c] = m[c];
    rstd[c] = sd[c];
  }
  for (int64_t n = 0; n < N; ++n)
    for (int64_t c = 0; c < w; ++c) {
      const T xh = (x[n * C + c] - m[c]) * sd[c];
      y[n * C + c] = pw ? xh * pw[c] + pb[c] : xh;
    }
}

// Backward of one chunk (dx only), pointers as above.
template <int W, typename T>
void instance_norm_chunk_backward(const T* x, const T* g, T* dx, int64_t N, int64_t C, int64_t w_rt, const T* pw,
                                  const T* mean, const T* rstd) {
  const int64_t w = W ? W : w_rt;
  T m[kNormChunk], sd[kNormChunk], mg[kNormChunk] = {}, mgx[kNormChunk] = {};
  for (int64_t c = 0; c < w; ++c) {
    m[c] = mean[c];
    sd[c] = rstd[c];
  }
  for (int64_t n = 0; n < N; ++n)
    for (int64_t c = 0; c < w; ++c) {
      const T dxh = g[n * C + c] * (pw ? pw[c] : T(1));
      mg[c] += dxh;
      mgx[c] += dxh * (x[n * C + c] - m[c]) * sd[c];
    }
  for (int64_t c = 0; c < w; ++c) {
    mg[c] /= N;
    mgx[c] /= N;
  }
  for (int64_t n = 0; n < N; ++n)
    for (int64_t c = 0; c < w; ++c) {
      const T dxh = g[n * C + c] * (pw ? pw[c] : T(1));
      dx[n * C + c] += sd[c] * (dxh - mg[c] - (x[n * C + c] - m[c]) * sd[c] * mgx[c]);
    }
}
}  // namespace

namespace {
// group_norm; `who` (group_norm or instance_norm: the op the caller called) names the errors.
template <typename T>
TensorT<T> group_norm_impl(Tape& tape, const TensorT<T>& x, int64_t groups, const TensorT<T>& w,
                           const TensorT<T>& b, T eps, const char* who) {
  check_contiguous(x, who);
  check_finite(x, who);
  COTREG_CHECK(x.ndim() == 2 || x.ndim() == 3,
               who << ": expects (N, C) or (B, N, C), got " << shape_str(x.shape));
  COTREG_CHECK(eps > T(0), who << ": eps must be > 0");
  const int64_t B = x.ndim() == 3 ? x.shape[0] : 1, N = x.shape[x.ndim() - 2], C = x.shape.back();
  COTREG_CHECK(groups > 0 && C % groups == 0,
               who << ": " << C << " channels not divisible into " << groups << " groups");
  COTREG_CHECK(N > 0, who << ": no points");
  check_affine(w, b, C, who);
  const bool affine = w.defined();
  const int64_t cg = C / groups, cnt = N * cg;
  TensorT<T> out = TensorT<T>::empty(x.shape);
  auto mean = std::make_shared<std::vector<T>>(B * groups);
  auto rstd = std::make_shared<std::vector<T>>(B * groups);
  const T* px = x.data();
  T* po = out.data();
  if (cg == 1) {  // instance norm: chunks of 16 channels swept row by row
    const int64_t chunks = (C + kNormChunk - 1) / kNormChunk;
    const T* pw = affine ? w.data() : nullptr;
    const T* pb = affine ? b.data() : nullptr;
#pragma omp parallel for collapse(2) if (x.numel() > 65536) schedule(static)
    for (int64_t bi = 0; bi < B; ++bi)
      for (int64_t ch = 0; ch < chunks; ++ch) {
        const int64_t c0 = ch * kNormChunk, wc = std::min(kNormChunk, C - c0), off = bi * N * C + c0;
        const T *cw = affine ? pw + c0 : nullptr, *cb = affine ? pb + c0 : nullptr;
        T *cm = mean->data() + bi * C + c0, *cs = rstd->data() + bi * C + c0;
        if (wc == kNormChunk) instance_norm_chunk<kNormChunk>(px + off, po + off, N, C, wc, eps, cw, cb, cm, cs);
        else instance_norm_chunk<0>(px + off, po + off, N, C, wc, eps, cw, cb, cm, cs);
      }
  } else {  // wider groups: group by group
    // element (bi, n, c) of group (bi, gi): px[(bi * N + n) * C + gi * cg + j]
#pragma omp parallel for collapse(2) if (x.numel() > 65536) schedule(static)
    for (int64_t bi = 0; bi < B; ++bi)
      for (int64_t gi = 0; gi < groups; ++gi) {
        const T* base = px + bi * N * C + gi * cg;
        T m = 0, v = 0;
        for (int64_t n = 0; n < N; ++n)
          for (int64_t j = 0; j < cg; ++j) m += base[n * C + j];
        m /= cnt;
        for (int64_t n = 0; n < N; ++n)
          for (int64_t j = 0; j < cg; ++j) v += (base[n * C + j] - m) * (base[n * C + j] - m);
        const T s = T(1) / std::sqrt(v / cnt + eps);
        (*mean)[bi * groups + gi] = m;
        (*rstd)[bi * groups + gi] = s;
        T* ob = po + bi * N * C + gi * cg;
        for (int64_t n = 0; n < N; ++n)
          for (int64_t j = 0; j < cg; ++j) {
            const T xh = (base[n * C + j] - m) * s;
            ob[n * C + j] = affine ? xh * w.data()[gi * cg + j] + b.data()[gi * cg + j] : xh;
          }
      }
  }
  std::vector<TensorT<T>> inputs{x};
  if (affine) inputs.insert(inputs.end(), {w, b});
  tape.record("group_norm", inputs, out, [x, w, b, out = out.grad_handle(), mean, rstd, B, N, C, groups, cg, cnt, affine] {
    const T* g = out.grad_data();
    const T* px = x.data();
    if (x.requires_grad() && cg == 1) {  // instance norm, as the forward
      T* dx = x.grad_data();
      const T* pw = affine ? w.data() : nullptr;
      const int64_t chunks = (C + kNormChunk - 1) / kNormChunk;
#pragma omp parallel for collapse(2) if (x.numel() > 65536) schedule(static)
      for (int64_t bi = 0; bi < B; ++bi)
        for (int64_t ch = 0; ch < chunks; ++ch) {
          const int64_t c0 = ch * kNormChunk, wc = std::min(kNormChunk, C - c0), off = bi * N * C + c0;
          const T* cw = affine ? pw + c0 : nullptr;
          const T *cm = mean->data() + bi * C + c0, *cs = rstd->data() + bi * C + c0;
          if (wc == kNormChunk) instance_norm_chunk_backward<kNormChunk>(px + off, g + off, dx + off, N, C, wc, cw, cm, cs);
          else instance_norm_chunk_backward<0>(px + off, g + off, dx + off, N, C, wc, cw, cm, cs);
        }
    } else if (x.requires_grad()) {
      T* dx = x.grad_data();
#pragma omp parallel for collapse(2) if (x.numel() > 65536) schedule(static)
      for (int64_t bi = 0; bi < B; ++bi)
        for (int64_t gi = 0; gi < groups; ++gi) {
          const int64_t off = bi * N * C + gi * cg;
          const T m = (*mean)[bi * groups + gi], s = (*rstd)[bi * groups + gi];
          T mg = 0, mgx = 0;
          for (int64_t n = 0; n < N; ++n)
            for (int64_t j = 0; j < cg; ++j) {
              const int64_t e = off + n * C + j;
              const T dxh = g[e] * (affine ? w.data()[gi * cg + j] : T(1));
              mg += dxh;
              mgx += dxh * (px[e] - m) * s;
            }
          mg /= cnt;
          mgx /= cnt;
          for (int64_t n = 0; n < N; ++n)
            for (int64_t j = 0; j < cg; ++j) {
              const int64_t e = off + n * C + j;
              const T dxh = g[e] * (affine ? w.data()[gi * cg + j] : T(1));
              dx[e] += s * (dxh - mg - (px[e] - m) * s * mgx);
            }
        }
    }
    if (affine && (w.requires_grad() || b.requires_grad())) {
      T* dw = w.requires_grad() ? w.grad_data() : nullptr;
      T* db = b.requires_grad() ? b.grad_data() : nullptr;
      for (int64_t bi = 0; bi < B; ++bi)
        for (int64_t n = 0; n < N; ++n)
          for (int64_t c = 0; c < C; ++c) {
            const int64_t e = (bi * N + n) * C + c, gi = c / cg;
            if (dw) dw[c] += g[e] * (px[e] - (*mean)[bi * groups + gi]) * (*rstd)[bi * groups + gi];
            if (db) db[c] += g[e];
          }
    }
  });
  return out;
}

}  // namespace

template <typename T>
TensorT<T> group_norm(Tape& tape, const TensorT<T>& x, int64_t groups, const TensorT<T>& w,
                      const TensorT<T>& b, T eps) {
  return group_norm_impl(tape, x, groups, w, b, eps, "group_norm");
}

template <typename T>
TensorT<T> instance_norm(Tape& tape, const TensorT<T>& x, const TensorT<T>& w, const TensorT<T>& b, T eps) {
  COTREG_CHECK(x.ndim() == 2 || x.ndim() == 3, "instance_norm: expects (N, C) or (B, N, C), got " << shape_str(x.shape));
  return group_norm_impl(tape, x, x.shape.back(), w, b, eps, "instance_norm");
}

#define COTREG_INSTANTIATE(T)                                                                                     \
  template TensorT<T> layer_norm<T>(Tape&, const TensorT<T>&, const TensorT<T>&, const TensorT<T>&, T);          \
  template TensorT<T> group_norm<T>(Tape&, const TensorT<T>&, int64_t, const TensorT<T>&, const TensorT<T>&, T); \
  template TensorT<T> instance_norm<T>(Tape&, const TensorT<T>&, const TensorT<T>&, const TensorT<T>&, T);
COTREG_INSTANTIATE(float)
COTREG_INSTANTIATE(double)
#undef COTREG_INSTANTIATE

}  // namespace cotreg::ag
