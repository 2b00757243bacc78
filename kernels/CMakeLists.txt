# biosph::kernels: data layout, neighbourhood, smoothing kernel, SIMD pair loops.
# Depends on xsimd and the standard library only (no TBB, no I/O).
add_library(biosph_kernels
  src/cell_list.cpp
  src/operators.cpp
  src/radix_sort.cpp)
add_library(biosph::kernels ALIAS biosph_kernels)
set_target_properties(biosph_kernels PROPERTIES EXPORT_NAME kernels OUTPUT_NAME biosph_kernels
                                                POSITION_INDEPENDENT_CODE ON)
target_include_directories(biosph_kernels PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(biosph_kernels PUBLIC xsimd)
target_compile_features(biosph_kernels PUBLIC cxx_std_20)

install(TARGETS biosph_kernels EXPORT biosphTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
