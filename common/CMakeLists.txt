# Header-only error helpers shared by every module.
add_library(cotreg_common INTERFACE)
target_link_libraries(cotreg_common INTERFACE cotreg_flags)
