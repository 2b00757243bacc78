cmake_minimum_required(VERSION 3.25)
# C is enabled because FindHDF5 (io/, later) needs it.
project(biosph VERSION 0.1.0 LANGUAGES C CXX
        DESCRIPTION "Multi-physics SPH simulation of biofilms")

# --- Options (explicit; nothing is switched on behind the user's back) -------------------------
option(BIOSPH_NATIVE "Compile every biosph target for the build machine (-march=native)" ON)
option(BIOSPH_BUILD_TESTS "Build the doctest suites and register them with CTest" ON)
option(BIOSPH_BUILD_BENCH "Build the Google Benchmark suites in bench/" ON)
option(BIOSPH_WERROR "Treat compiler warnings as errors" OFF)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# One instruction set for the whole build (TOOLCHAIN.md: inline code compiled with different
# flags must never meet in one binary). It is a directory-wide compile option, not a usage
# requirement: the installed package does not force -march on its consumers, and no public
# function signature carries a SIMD type.
if(BIOSPH_NATIVE)
  add_compile_options(-march=native)
endif()
add_compile_options(-Wall -Wextra -Wpedantic -Wshadow)
# GCC 12 warns inside its own avx512fintrin.h (_mm512_undefined_* in masked intrinsics, GCC bug
# 105593) wherever xsimd's AVX-512 code is inlined; the warning says nothing about our code.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  add_compile_options(-Wno-maybe-uninitialized -Wno-uninitialized)
endif()
if(BIOSPH_WERROR)
  add_compile_options(-Werror)
endif()

# --- Dependencies (Debian 12 packages, installed by tools/quickstart.sh) -------------------------
find_package(xsimd 8 REQUIRED)
if(NOT TARGET xtl)
  # Debian's xsimd config links a bare "xtl"; an empty stand-in keeps ld from failing.
  add_library(xtl INTERFACE IMPORTED GLOBAL)
endif()
find_package(TBB 2021 REQUIRED COMPONENTS tbb)
find_package(Eigen3 3.4 REQUIRED NO_MODULE) # small eigen-decompositions, the nutrient's sparse solve
find_package(CGAL 5 REQUIRED) # alpha shapes (the free surface, physics/src/surface_alpha.cpp)
set(HDF5_PREFER_PARALLEL OFF)
find_package(HDF5 REQUIRED COMPONENTS C)     # snapshots (io/)
find_package(tomlplusplus 3 REQUIRED)        # case files (io/)
find_package(CLI11 2 REQUIRED)               # the biosph command line (tools/)

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

add_subdirectory(kernels)
add_subdirectory(physics)
add_subdirectory(graph)
add_subdirectory(io)
add_subdirectory(tools)

if(BIOSPH_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(BIOSPH_BUILD_BENCH)
  add_subdirectory(bench)
endif()

# --- Install / export --------------------------------------------------------------------------
install(EXPORT biosphTargets NAMESPACE biosph:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/biosph)
configure_package_config_file(cmake/biosphConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/biosphConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/biosph)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/biosphConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/biosphConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/biosphConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/biosph)
