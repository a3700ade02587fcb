# cross_source: the 3DCSR protocol (Table 4) and the Kinect-frame vs fused-fragment proxy.
add_library(cotreg_exp_cross_source csr.cc csr_table.cc)
target_link_libraries(cotreg_exp_cross_source PUBLIC cotreg_experiment cotreg_registration cotreg_train_data cotreg_io cotreg_geometry cotreg_flags)
cotreg_add_experiment(cross_source SOURCES cross_source.cc LIBS cotreg_exp_cross_source)
