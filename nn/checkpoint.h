// Training checkpoints: parameters, optimiser state, RNG state, step/epoch and config in one
// file. Layout: magic "COTREGCK" (8 bytes), format version (uint32 LE), FNV-1a 64 checksum of
// the payload (uint64 LE), payload size (uint64 LE), payload = cereal PortableBinaryArchive of
// Checkpoint; version 2 appends the parameter average (average_decay, average_updates,
// averages), written only when a checkpoint has one, so files without it stay version 1 byte
// for byte. Written to "<path>.tmp.<pid>" then renamed, so a crash never leaves a torn file.
#pragma once

#include <cstdint>
#include <random>
#include <string>
#include <string_view>
#include <vector>

#include "nn/average.h"
#include "nn/optim.h"
#include "nn/params.h"

namespace cotreg::nn {

constexpr uint32_t kCheckpointVersion = 1;          // without a parameter average
constexpr uint32_t kCheckpointVersionAverage = 2;   // with one (both are read)

struct TensorRecord {
  std::string name;
  std::vector<int64_t> shape;
  std::vector<float> values;
  template <class Archive>
  void serialize(Archive& ar) { ar(name, shape, values); }
};

struct Checkpoint {
  int64_t step = 0;
  int64_t epoch = 0;
  std::string config;                      // the training configuration (e.g. JSON text)
  std::string rng_state;                   // rng_state_save() of the training RNG
  std::vector<TensorRecord> params;
  bool has_optimizer = false;
  int32_t optimizer_kind = 0;              // OptimizerKind
  int64_t optimizer_step = 0;
  std::vector<TensorRecord> optimizer_state;  // "m.<param>" and (Adam) "v.<param>"
  // The parameter average (nn/average.h), empty when the run keeps none (version 1 files).
  double average_decay = 0;
  int64_t average_updates = 0;
  std::vector<TensorRecord> averages;      // "avg.<param>"
  template <class Archive>
  void serialize(Archive& ar) {  // the version-1 fields; checkpoint_save/load add the average
    ar(step, epoch, config, rng_state, params, has_optimizer, optimizer_kind, optimizer_step, optimizer_state);
  }
};

// Snapshot of the parameters (and optimiser, if given).
Checkpoint checkpoint_capture(const NamedParams& params, const Optimizer* opt, int64_t step, int64_t epoch,
                              const std::string& config, const std::string& rng_state);
// Copies values back. Throws one error listing every missing, unexpected and wrongly shaped
// tensor by name; nothing is modified unless all match.
void checkpoint_restore(const Checkpoint& ckpt, NamedParams& params, Optimizer* opt);

// Adds / restores the parameter average. Restoring throws, listing every missing, unexpected or
// wrongly shaped tensor, when the checkpoint has no average or one of another decay; nothing
// is modified unless all match.
void checkpoint_capture_average(Checkpoint& ckpt, const ParamAverage& avg);
void checkpoint_restore_average(const Checkpoint& ckpt, ParamAverage& avg);

void checkpoint_save(const std::string& path, const Checkpoint& ckpt);
// Throws naming the file and the problem: missing file, bad magic, unsupported version,
// truncated payload, checksum mismatch, undecodable payload.
Checkpoint checkpoint_load(const std::string& path);

std::string rng_state_save(const std::mt19937_64& rng);
std::mt19937_64 rng_state_load(const std::string& state);

uint64_t fnv1a64(const char* data, size_t n);
// The same as 16 lower-case hex digits: a file's identity in a resume check ("model_fnv1a").
std::string fnv1a64_hex(std::string_view bytes);

}  // namespace cotreg::nn
