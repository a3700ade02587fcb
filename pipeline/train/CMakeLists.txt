# Training data: self-supervised crop pairs and ground-truth supervision (labels, correspondences).
add_library(cotreg_train_data
  crop_pairs.cc
  supervision.cc)
target_link_libraries(cotreg_train_data PUBLIC cotreg_geometry cotreg_common cotreg_flags)
