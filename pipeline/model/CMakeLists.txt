# The COTReg model (issue 6): overlap attention, patches, losses, forward, matching.
add_library(cotreg_model
  losses.cc
  overlap_attention.cc
  patches.cc
  cotreg.cc)
target_link_libraries(cotreg_model PUBLIC cotreg_kpconv cotreg_ot cotreg_nn cotreg_autograd cotreg_train_data
  cotreg_geometry cotreg_common cotreg_flags)
