#include "ot/op.h"

#include "common/check.h"

namespace cotreg::ot {

void CoupledOtOpOptions::validate() const {
  solver.validate();
  COTREG_CHECK(checkpoint_every >= 1, "CoupledOtOpOptions: checkpoint_every must be >= 1, got " << checkpoint_every);
}

namespace {

template <typename T>
using RowMat = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

template <typename T>
Mat<T> to_mat(const ag::TensorT<T>& x, const char* name, long rows, long cols) {
  ag::check_contiguous(x, "coupled_ot_op");
  COTREG_CHECK(x.shape.size() == 2 && x.shape[0] == rows && x.shape[1] == cols,
               "coupled_ot_op: " << name << " must be (" << rows << ", " << cols << ")");
  return Eigen::Map<const RowMat<T>>(x.data(), rows, cols);
}

template <typename T>
Vec<T> to_vec(const ag::TensorT<T>& x, const char* name, long n) {
  ag::check_contiguous(x, "coupled_ot_op");
  COTREG_CHECK(x.shape.size() == 1 && x.shape[0] == n, "coupled_ot_op: " << name << " must be (" << n << ")");
  return Eigen::Map<const Vec<T>>(x.data(), n);
}

template <typename T>
void add_mat(const ag::TensorT<T>& x, const Mat<T>& g) {
  if (!x.requires_grad()) return;
  Eigen::Map<RowMat<T>>(x.grad_data(), g.rows(), g.cols()) += g;
}

template <typename T>
void add_vec(const ag::TensorT<T>& x, const Vec<T>& g) {
  if (!x.requires_grad()) return;
  Eigen::Map<Vec<T>>(x.grad_data(), g.size()) += g;
}

// What the backward closure needs: the inputs as Eigen matrices, the forward and its trace.
template <typename T>
struct OpState {
  Mat<T> Cpq, Cp, Cq;
  Vec<T> mu, nu;
  CoupledOtResult<T> fwd;
  CoupledOtTrace<T> trace;
};

}  // namespace

template <typename T>
ag::TensorT<T> coupled_ot_op(ag::Tape& tape, const ag::TensorT<T>& Cpq, const ag::TensorT<T>& Cp,
                             const ag::TensorT<T>& Cq, const ag::TensorT<T>& mu, const ag::TensorT<T>& nu,
                             const CoupledOtOpOptions& opt, CoupledOtResult<T>* diag) {
  opt.validate();
  COTREG_CHECK(Cpq.shape.size() == 2, "coupled_ot_op: Cpq must be 2-D (N, M)");
  const long N = Cpq.shape[0], M = Cpq.shape[1];
  auto st = std::make_shared<OpState<T>>();
  st->Cpq = to_mat(Cpq, "Cpq", N, M);
  st->Cp = to_mat(Cp, "Cp", N, N);
  st->Cq = to_mat(Cq, "Cq", M, M);
  st->mu = to_vec(mu, "mu", N);
  st->nu = to_vec(nu, "nu", M);
  const bool record = tape.needs_grad({Cpq, Cp, Cq, mu, nu});
  // Refused before the forward solve (coupled_ot_backward would refuse it only in the backward).
  COTREG_CHECK(!record || opt.solver.eps_scaling_stages == 0,
               "coupled_ot_op: eps-scaling (eps_scaling_stages = "
                   << opt.solver.eps_scaling_stages
                   << ") is not differentiated; set it to 0 when an input requires grad (or run "
                      "under NoGradGuard)");
  st->trace.checkpoint_every = opt.checkpoint_every;
  st->fwd = coupled_ot<T>(st->Cpq, st->Cp, st->Cq, st->mu, st->nu, opt.solver, record ? &st->trace : nullptr);
  COTREG_CHECK(st->fwd.status == CoupledStatus::Ok,
               "coupled_ot_op: the forward solve failed: " << to_string(st->fwd.status) << " (" << st->fwd.message << ")");
  ag::TensorT<T> out = ag::TensorT<T>::empty({N, M});
  Eigen::Map<RowMat<T>>(out.data(), N, M) = st->fwd.plan;
  if (diag) *diag = st->fwd;
  if (record) {
    const GradMode mode = opt.mode;
    const CoupledOtOptions sopt = opt.solver;
    tape.record("coupled_ot", {Cpq, Cp, Cq, mu, nu}, out, [st, sopt, mode, Cpq, Cp, Cq, mu, nu, out] {
      const Mat<T> dplan = Eigen::Map<const RowMat<T>>(out.grad_data(), out.shape[0], out.shape[1]);
      const auto g = coupled_ot_backward<T>(st->Cpq, st->Cp, st->Cq, st->mu, st->nu, sopt, st->fwd, st->trace,
                                            dplan, Mat<T>(), mode);
      add_mat(Cpq, g.dCpq);
      add_mat(Cp, g.dCp);
      add_mat(Cq, g.dCq);
      add_vec(mu, g.dmu);
      add_vec(nu, g.dnu);
    });
  }
  return out;
}

#define COTREG_OP_INSTANTIATE(T)                                                                             \
  template ag::TensorT<T> coupled_ot_op<T>(ag::Tape&, const ag::TensorT<T>&, const ag::TensorT<T>&,        \
                                           const ag::TensorT<T>&, const ag::TensorT<T>&,                    \
                                           const ag::TensorT<T>&, const CoupledOtOpOptions&,                \
                                           CoupledOtResult<T>*);
COTREG_OP_INSTANTIATE(float)
COTREG_OP_INSTANTIATE(double)
#undef COTREG_OP_INSTANTIATE

}  // namespace cotreg::ot
