// Define-by-run tape. Every differentiable op runs its forward eagerly and, when at least one
// input requires a gradient (and recording is on), appends one Entry {op name, inputs' slots,
// output slot, backward closure}. backward(tape, loss) seeds d(loss) = 1 and runs the closures
// in reverse order; each closure reads its output's gradient and ACCUMULATES (+=) into the
// gradients of those inputs that require one. Afterwards the tape is cleared, which releases
// every intermediate buffer the closures captured (pass retain = true to keep it).
//
// Writing a custom op (see docs/autograd.md):
//   Tensor out = Tensor::empty(shape);            ... forward into out.data() ...
//   tape.record("my_op", {a, b}, out, [a, b, out]() mutable {
//     const float* dout = out.grad_data();
//     if (a.requires_grad()) { float* da = a.grad_data(); ... da[i] += ... }
//     if (b.requires_grad()) { ... }
//   });
// record() does nothing (and `out` stays a no-grad tensor) when no input requires grad or a
// NoGradGuard is active, so the closure may capture freely.
#pragma once

#include <cstdint>
#include <functional>
#include <initializer_list>
#include <string>
#include <vector>

#include "autograd/tensor.h"

namespace cotreg::ag {

class Tape {
 public:
  struct Entry {
    const char* op;
    std::function<void()> backward;
    std::shared_ptr<void> output_slot;     // the output's GradSlot<T>, kept alive for the walk
    bool (*output_has_grad)(const void*);  // did any gradient reach the output?
    void (*reset_grad)(void*);             // drop the output's gradient before a new pass
  };

  Tape() : id_(next_id()) {}
  Tape(const Tape&) = delete;
  Tape& operator=(const Tape&) = delete;
  ~Tape() { clear(); }

  // True when an op with these inputs must record (recording on and some input needs grad).
  // Use it to skip caching forward intermediates that only the backward needs.
  template <typename T>
  bool needs_grad(std::initializer_list<TensorT<T>> inputs) const {
    if (!enabled_) return false;
    for (const auto& x : inputs)
      if (x.requires_grad()) return true;
    return false;
  }
  template <typename T>
  bool needs_grad(const std::vector<TensorT<T>>& inputs) const {
    if (!enabled_) return false;
    for (const auto& x : inputs)
      if (x.requires_grad()) return true;
    return false;
  }

  // Append an op. Marks `out` as requiring grad and produced by this entry. Returns whether it
  // recorded. `out` must be a fresh tensor (not a leaf that already requires grad).
  // An input that requires grad and was produced on another tape is refused (cotreg::Error
  // naming the op): this tape's backward could never reach it, so its gradient would be 0.
  template <typename T>
  bool record(const char* op, std::initializer_list<TensorT<T>> inputs, TensorT<T>& out,
              std::function<void()> backward) {
    return needs_grad(inputs) && check_same_tape(op, inputs) && push(op, out, std::move(backward));
  }
  template <typename T>
  bool record(const char* op, const std::vector<TensorT<T>>& inputs, TensorT<T>& out,
              std::function<void()> backward) {
    return needs_grad(inputs) && check_same_tape(op, inputs) && push(op, out, std::move(backward));
  }

  // Unique per Tape object in this process (never 0, never reused: a destroyed tape's address
  // may be, so tensors name their tape by this id).
  uint64_t id() const { return id_; }
  size_t size() const { return entries_.size(); }
  bool enabled() const { return enabled_; }
  void clear();  // drops every closure (and the intermediates they hold)
  const std::vector<Entry>& entries() const { return entries_; }

  // Runs closures [0, end) in reverse. With release, frees each op's output gradient and
  // closure right after it ran. Used by backward().
  void run_backward(int64_t end, bool release);
  void reset_intermediate_grads(int64_t end);

 private:
  friend class NoGradGuard;
  static uint64_t next_id();
  template <typename Inputs>
  bool check_same_tape(const char* op, const Inputs& inputs) const {
    for (const auto& x : inputs)
      COTREG_CHECK(
          !x.slot->requires_grad || x.slot->producer < 0 || x.slot->tape_id == id_,
          "tape.record("
              << op
              << "): an input was produced on another tape (mixing tapes: "
                 "this tape's backward would not reach it); record the whole graph on one tape");
    return true;
  }
  template <typename T>
  bool push(const char* op, TensorT<T>& out, std::function<void()> backward) {
    COTREG_CHECK(out.slot->producer < 0 && !out.slot->requires_grad,
                 "tape.record(" << op << "): output must be a fresh tensor, not a leaf or the "
                                   "output of another op");
    out.slot->requires_grad = true;
    out.slot->producer = static_cast<int64_t>(entries_.size());
    out.slot->tape_id = id_;
    entries_.push_back(Entry{op, std::move(backward), out.slot,
                             [](const void* s) { return static_cast<const GradSlot<T>*>(s)->grad != nullptr; },
                             [](void* s) { static_cast<GradSlot<T>*>(s)->grad.reset(); }});
    return true;
  }
  std::vector<Entry> entries_;
  uint64_t id_;
  bool enabled_ = true;
};

// Disables recording on a tape for its lifetime (inference, optimiser updates).
class NoGradGuard {
 public:
  explicit NoGradGuard(Tape& tape) : tape_(tape), prev_(tape.enabled_) { tape_.enabled_ = false; }
  ~NoGradGuard() { tape_.enabled_ = prev_; }
  NoGradGuard(const NoGradGuard&) = delete;
  NoGradGuard& operator=(const NoGradGuard&) = delete;

 private:
  Tape& tape_;
  bool prev_;
};

// Reverse pass from `loss` (any shape; seeded with ones, i.e. d(sum(loss))). Throws a clear
// error if `loss` was not produced on `tape` (no graph). Leaf gradients accumulate across calls
// until zero_grad(). Unless `retain` is true, gradients of non-leaf tensors (op outputs) are
// freed as the walk passes them (as torch does without retain_grad) and the tape is cleared;
// with `retain`, the tape and all gradients stay, for a second pass or for inspection.
template <typename T>
void backward(Tape& tape, TensorT<T>& loss, bool retain = false);
// Same with an explicit seed gradient dloss (same shape as loss).
template <typename T>
void backward(Tape& tape, TensorT<T>& loss, const TensorT<T>& dloss, bool retain = false);

// Accumulate src (n values) into dst. Helper for backward closures.
template <typename T>
inline void accumulate(T* dst, const T* src, int64_t n) {
  for (int64_t i = 0; i < n; ++i) dst[i] += src[i];
}

}  // namespace cotreg::ag
