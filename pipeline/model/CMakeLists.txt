# The COTReg model (issue 6): losses so far.
add_library(cotreg_model
  losses.cc)
target_link_libraries(cotreg_model PUBLIC cotreg_autograd cotreg_common cotreg_flags)
