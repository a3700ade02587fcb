# lidar: the KITTI protocol (Table 3). The loader and the pairs are a library so
# tests/experiments/lidar can use them.
add_library(cotreg_exp_lidar kitti_odometry.cc lidar_pairs.cc)
target_link_libraries(cotreg_exp_lidar PUBLIC cotreg_io cotreg_geometry cotreg_metrics cotreg_flags nlohmann_json::nlohmann_json)
cotreg_add_experiment(lidar SOURCES lidar.cc LIBS cotreg_exp_lidar)
