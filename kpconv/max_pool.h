// Max pooling over neighbour rows (the shortcut of resnetb_strided, peer-spec §1.4), as the peers:
// the shadow row is a ZERO feature row that takes part in the max (torch.cat(x, zeros) then
// gather + max), so a row with any shadow entry has max >= 0.
#pragma once

#include "autograd/tape.h"
#include "autograd/tensor.h"
#include "kpconv/neighbor_table.h"

namespace cotreg {

// feats: (M, C); pools: (N, H) with shadow M. Returns (N, C): out[q, c] = max over h of
// x[pools(q, h), c] with x[M, :] = 0. The gradient goes to the first maximising entry (column
// order); none when that entry is the shadow row.
template <typename T>
ag::TensorT<T> kpconv_max_pool(ag::Tape& tape, const ag::TensorT<T>& feats, const NeighborTable& pools);

}  // namespace cotreg
