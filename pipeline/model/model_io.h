// Model files: an nn/ checkpoint (atomic write, version, checksum) holding the trainable
// parameters, the fixed buffers (KPConv kernel points) and the model config as JSON, so a file
// alone rebuilds the exact network. Training checkpoints (pipeline/train/trainer.h) are the same
// format plus the optimiser state.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "nn/checkpoint.h"
#include "pipeline/model/cotreg.h"

namespace cotreg {

// Parameters followed by buffers, the list a checkpoint stores.
nn::NamedParams cotreg_model_state(const CotregModel& model);

void cotreg_model_save(const std::string& path, const CotregModel& model);
// Throws cotreg::Error naming the file: unreadable, corrupt, a config that does not parse, or
// tensors that are missing, unexpected or wrongly shaped.
CotregModel cotreg_model_load(const std::string& path);
// Writes `out_path`: the model of `in_path` with the inference override `ot_override` (as
// `--ot-override`: coarse_ot / fine_ot solver keys, overlap_marginals; null or {} = unchanged)
// and, unless empty, the CLI's default test-time rotation search `rotation_search` ("none",
// "t12", "o24", "i60", "plane") stored in its config, so `--model out_path` runs those settings
// by default. The weights are copied bit for bit. inner_tol cannot be stored in a model config
// and is an error, as are the override's own errors, an unknown rotation search and an
// `out_path` that is `in_path` (write a new file; the old settings stay recoverable).
void cotreg_model_retune(const std::string& in_path, const nlohmann::json& ot_override, const std::string& out_path,
                         const std::string& rotation_search = "");
// Rebuilds the model a checkpoint describes and restores its tensors; a training checkpoint
// with a parameter average (average_decay) gives the averaged weights, as its run's model.bin.
CotregModel cotreg_model_from_checkpoint(const nn::Checkpoint& ckpt, const std::string& what);

}  // namespace cotreg
