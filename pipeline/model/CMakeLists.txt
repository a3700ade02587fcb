# The COTReg model (issue 6): overlap attention, patches, losses, forward, matching, model files.
add_library(cotreg_model
  losses.cc
  overlap_attention.cc
  patches.cc
  cotreg.cc
  config_json.cc
  model_io.cc
  register_learned.cc
  rotation_search.cc)
target_link_libraries(cotreg_model PUBLIC cotreg_registration cotreg_metrics cotreg_io cotreg_kpconv cotreg_ot cotreg_nn cotreg_autograd cotreg_train_data
  cotreg_geometry cotreg_common cotreg_flags nlohmann_json::nlohmann_json)
