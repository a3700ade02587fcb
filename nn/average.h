// Parameter averaging: an exponential moving average of the weights over the optimiser steps
// (Polyak averaging; the "EMA of weights" of e.g. Tarvainen & Valpola 2017 and timm):
//   a_t = decay * a_{t-1} + (1 - decay) * w_t,   a_0 = w_0 (the initial weights).
// It never changes the training trajectory (the optimiser steps the raw weights); the averaged
// weights are what a trainer may save as its model. With decay 0.999 it averages over the last
// ~1000 steps; the initial weights keep decay^t of the mass (0.8 % after 4800 steps).
#pragma once

#include <cstdint>
#include <vector>

#include "nn/params.h"

namespace cotreg::nn {

struct ParamAverage {
  double decay = 0.999;                 // in (0, 1)
  NamedParams params;                   // handles of the averaged (raw, trained) parameters
  int64_t updates = 0;                  // param_average_update calls so far
  std::vector<std::vector<float>> values;  // the averages, in params' order, same shapes
};

// Starts the average at the parameters' current values. Throws if decay is not in (0, 1).
ParamAverage param_average_create(const NamedParams& params, double decay);
// a += (1 - decay) (w - a) for every parameter: call after each optimiser step.
void param_average_update(ParamAverage& avg);
// Exchanges the averages with the parameters' values (bit for bit), e.g. to validate or save
// the averaged model; a second call restores the raw weights.
void param_average_swap(ParamAverage& avg);

}  // namespace cotreg::nn
