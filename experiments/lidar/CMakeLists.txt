# lidar: the KITTI protocol (Table 3). The loader, the pairs and the table rows are a library so
# tests/experiments/lidar can use them.
add_library(cotreg_exp_lidar kitti_odometry.cc lidar_pairs.cc lidar_table.cc)
target_link_libraries(cotreg_exp_lidar PUBLIC cotreg_experiment cotreg_io cotreg_geometry cotreg_metrics cotreg_flags nlohmann_json::nlohmann_json)
cotreg_add_experiment(lidar SOURCES lidar.cc LIBS cotreg_exp_lidar)
