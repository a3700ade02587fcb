# Training data: self-supervised crop pairs and ground-truth supervision (labels, correspondences).
add_library(cotreg_train_data
  crop_pairs.cc
  supervision.cc)
target_link_libraries(cotreg_train_data PUBLIC cotreg_geometry cotreg_common cotreg_flags)

# The training loop (`cotreg train`), above the model.
add_library(cotreg_trainer trainer.cc validation.cc train_plot.cc crop_set.cc)
target_link_libraries(cotreg_trainer PUBLIC cotreg_model cotreg_train_data cotreg_io cotreg_metrics cotreg_nn cotreg_flags
  nlohmann_json::nlohmann_json)
