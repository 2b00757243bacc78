find_package(doctest REQUIRED)
include(doctest)

# One executable per part; every test case is its own CTest test carrying the part's label, so
# `ctest -L kernels` runs that part.
add_executable(test_kernels
  kernels/main.cpp
  kernels/test_cell_list.cpp
  kernels/test_smoothing_kernel.cpp
  kernels/test_morton.cpp
  kernels/test_operators.cpp
  kernels/test_parallel.cpp
  kernels/test_particle_buffer.cpp)
target_include_directories(test_kernels PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(test_kernels PRIVATE biosph::kernels biosph::graph doctest::doctest)
doctest_discover_tests(test_kernels ADD_LABELS 0 PROPERTIES LABELS kernels)

add_executable(test_graph kernels/main.cpp graph/test_pipeline.cpp graph/test_scheduler.cpp)
target_include_directories(test_graph PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(test_graph PRIVATE biosph::graph doctest::doctest)
doctest_discover_tests(test_graph ADD_LABELS 0 PROPERTIES LABELS graph)

add_executable(test_physics kernels/main.cpp physics/test_integrator.cpp physics/test_pair_once.cpp
                            physics/test_solid_law.cpp)
target_include_directories(test_physics PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(test_physics PRIVATE biosph::graph doctest::doctest)
doctest_discover_tests(test_physics ADD_LABELS 0 PROPERTIES LABELS physics)

add_executable(test_verification kernels/main.cpp verification/test_fluid.cpp
                                 verification/test_solid.cpp verification/test_interface.cpp
                                 verification/test_total_lagrangian.cpp
                                 verification/test_nutrient.cpp)
target_include_directories(test_verification PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(test_verification PRIVATE biosph::graph doctest::doctest)
doctest_discover_tests(test_verification ADD_LABELS 0 PROPERTIES LABELS verification)

add_executable(test_io kernels/main.cpp io/test_case_file.cpp)
target_link_libraries(test_io PRIVATE biosph::io hdf5::hdf5 doctest::doctest)
target_compile_definitions(test_io PRIVATE BIOSPH_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}")
doctest_discover_tests(test_io ADD_LABELS 0 PROPERTIES LABELS io)

# The command line, as a user runs it (label tools): Debian's python3 with h5py.
add_test(NAME tools.cli
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tools/test_cli.py
    --biosph $<TARGET_FILE:biosph> --root ${PROJECT_SOURCE_DIR}
    --work ${CMAKE_CURRENT_BINARY_DIR}/cli-check)
set_tests_properties(tools.cli PROPERTIES LABELS tools TIMEOUT 600)
add_test(NAME tools.resolution_study
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tools/test_study.py
    --biosph $<TARGET_FILE:biosph> --root ${PROJECT_SOURCE_DIR}
    --work ${CMAKE_CURRENT_BINARY_DIR}/study-check)
set_tests_properties(tools.resolution_study PROPERTIES LABELS tools TIMEOUT 600)
add_test(NAME tools.plate_continuum
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tools/test_plate_continuum.py
    --biosph $<TARGET_FILE:biosph> --root ${PROJECT_SOURCE_DIR}
    --work ${CMAKE_CURRENT_BINARY_DIR}/plate-continuum-check)
set_tests_properties(tools.plate_continuum PROPERTIES LABELS tools TIMEOUT 600)

# The installed package, consumed by a separate CMake project (tests/install).
add_test(NAME install.consumer
  COMMAND ${CMAKE_COMMAND}
    -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DBUILD_DIR=${PROJECT_BINARY_DIR}
    -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/install-check
    -DGENERATOR=${CMAKE_GENERATOR}
    -P ${CMAKE_CURRENT_SOURCE_DIR}/install/run.cmake)
set_tests_properties(install.consumer PROPERTIES LABELS kernels TIMEOUT 600)
