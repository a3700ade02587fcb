# One gtest binary per module; each tests/<module>/CMakeLists.txt calls cotreg_add_tests().
add_subdirectory(common)
add_subdirectory(pipeline)
add_subdirectory(autograd)
add_subdirectory(nn)
add_subdirectory(kpconv)
add_subdirectory(ot)
add_subdirectory(scripts)

