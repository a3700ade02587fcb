#include "autograd/tape.h"

#include <atomic>

namespace cotreg::ag {

uint64_t Tape::next_id() {
  static std::atomic<uint64_t> counter{0};
  return ++counter;
}

void Tape::clear() {
  // Destroy closures newest first so captured intermediates are freed in reverse creation order.
  while (!entries_.empty()) entries_.pop_back();
}

void Tape::run_backward(int64_t end, bool release) {
  COTREG_CHECK(end >= 0 && end <= static_cast<int64_t>(entries_.size()), "tape: bad backward range " << end);
  for (int64_t i = end - 1; i >= 0; --i) {
    Entry& e = entries_[i];
    if (e.output_has_grad(e.output_slot.get())) e.backward();  // else no gradient reached this op
    if (release) {
      // Every consumer of this output ran before (reverse order): its gradient and the closure's
      // captured buffers are dead now. Freeing them here keeps the backward's peak memory low.
      e.reset_grad(e.output_slot.get());
      e.backward = nullptr;
    }
  }
}

void Tape::reset_intermediate_grads(int64_t end) {
  for (int64_t i = 0; i < end; ++i) entries_[i].reset_grad(entries_[i].output_slot.get());
}

template <typename T>
void backward(Tape& tape, TensorT<T>& loss, const TensorT<T>& dloss, bool retain) {
  COTREG_CHECK(loss.requires_grad(),
               "backward: the tensor does not require grad (no graph: was it computed from inputs that "
               "require grad, outside a NoGradGuard?)");
  COTREG_CHECK(loss.slot->producer >= 0 && loss.slot->tape_id == tape.id(),
               "backward: the tensor was not produced on this tape (leaf or another tape)");
  COTREG_CHECK(loss.slot->producer < static_cast<int64_t>(tape.size()) &&
                   tape.entries()[loss.slot->producer].output_slot.get() == loss.slot.get(),
               "backward: the tape no longer holds this tensor's graph (already run backward without retain?)");
  check_same_shape(loss, dloss, "backward: seed gradient");
  check_contiguous(dloss, "backward: seed gradient");
  // Intermediate gradients from an earlier pass over a retained tape must not leak into this one.
  tape.reset_intermediate_grads(loss.slot->producer + 1);
  T* g = loss.grad_data();
  accumulate(g, dloss.data(), loss.numel());
  tape.run_backward(loss.slot->producer + 1, /*release=*/!retain);
  if (!retain) tape.clear();
}

template <typename T>
void backward(Tape& tape, TensorT<T>& loss, bool retain) {
  backward(tape, loss, TensorT<T>::full(loss.shape, T(1)), retain);
}

template void backward<float>(Tape&, TensorT<float>&, bool);
template void backward<double>(Tape&, TensorT<double>&, bool);
template void backward<float>(Tape&, TensorT<float>&, const TensorT<float>&, bool);
template void backward<double>(Tape&, TensorT<double>&, const TensorT<double>&, bool);

}  // namespace cotreg::ag
