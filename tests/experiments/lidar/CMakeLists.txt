cotreg_add_tests(experiment_lidar_tests
  SOURCES kitti_odometry_test.cc lidar_pairs_test.cc lidar_table_test.cc
  LIBS cotreg_exp_lidar cotreg_io cotreg_metrics)
