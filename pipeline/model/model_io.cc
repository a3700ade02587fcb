#include "pipeline/model/model_io.h"

#include "common/check.h"
#include "pipeline/io/file_util.h"
#include "pipeline/model/config_json.h"

namespace cotreg {

nn::NamedParams cotreg_model_state(const CotregModel& model) {
  nn::NamedParams all = cotreg_model_parameters(model);
  const nn::NamedParams buffers = cotreg_model_buffers(model);
  for (size_t k = 0; k < buffers.size(); ++k) all.add(buffers.names[k], buffers.tensors[k]);
  return all;
}

void cotreg_model_save(const std::string& path, const CotregModel& model) {
  const nn::Checkpoint ckpt =
      nn::checkpoint_capture(cotreg_model_state(model), nullptr, 0, 0, cotreg_config_to_json(model.config).dump(), "");
  nn::checkpoint_save(path, ckpt);
}

void cotreg_model_retune(const std::string& in_path, const nlohmann::json& ot_override, const std::string& out_path,
                         const std::string& rotation_search) {
  io_check_output_path(out_path, "retune --out", {{"the input model", in_path}});  // a new file, not the old one
  CotregModel m = cotreg_model_load(in_path);
  if (!ot_override.is_null()) cotreg_config_override_ot(m.config, ot_override, in_path + " (retune)");
  COTREG_CHECK(m.config.coarse_ot.inner_tol == 0 && m.config.fine_ot.inner_tol == 0,
               "retune " << in_path << ": inner_tol is inference-only and cannot be stored in a model file "
                         "(pass it with --ot-override at run time)");
  if (!rotation_search.empty()) {
    m.config.rotation_search = rotation_search;
    try {
      m.config.validate();
    } catch (const Error& e) {
      throw Error("retune " + in_path + ": " + e.what());
    }
  }
  cotreg_model_save(out_path, m);
}

CotregModel cotreg_model_from_checkpoint(const nn::Checkpoint& ckpt, const std::string& what) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(ckpt.config);
  } catch (const nlohmann::json::exception& e) {
    throw Error(what + ": the stored model config is not valid JSON (" + e.what() + ")");
  }
  if (j.contains("model")) j = j.at("model");  // a training checkpoint stores the whole train config
  // Every parameter and kernel-point buffer comes from the checkpoint (restore refuses a partial
  // one), so the kernel disposition of a new model would be wasted work.
  CotregModel model = cotreg_model_make(cotreg_config_from_json(j, what), KernelInit::kForRestore);
  nn::NamedParams state = cotreg_model_state(model);
  try {
    nn::checkpoint_restore(ckpt, state, nullptr);
    if (!ckpt.averages.empty()) {  // a run with average_decay: its model is the average (as model.bin)
      nn::ParamAverage avg = nn::param_average_create(cotreg_model_parameters(model), ckpt.average_decay);
      nn::checkpoint_restore_average(ckpt, avg);
      nn::param_average_swap(avg);
    }
  } catch (const Error& e) {
    throw Error(what + ": " + e.what());
  }
  return model;
}

CotregModel cotreg_model_load(const std::string& path) {
  return cotreg_model_from_checkpoint(nn::checkpoint_load(path), path);
}

}  // namespace cotreg
