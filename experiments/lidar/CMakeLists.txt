# lidar: the KITTI protocol (Table 3). The loader is a library so tests/experiments/lidar can use it.
add_library(cotreg_exp_lidar kitti_odometry.cc)
target_link_libraries(cotreg_exp_lidar PUBLIC cotreg_io cotreg_geometry cotreg_flags)
cotreg_add_experiment(lidar SOURCES lidar.cc LIBS cotreg_exp_lidar)
