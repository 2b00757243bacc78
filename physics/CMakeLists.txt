# biosph::physics: stages and per-pair laws (header-only for now). No TBB, no I/O.
add_library(biosph_physics INTERFACE)
add_library(biosph::physics ALIAS biosph_physics)
set_target_properties(biosph_physics PROPERTIES EXPORT_NAME physics)
target_include_directories(biosph_physics INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(biosph_physics INTERFACE biosph::kernels)
install(TARGETS biosph_physics EXPORT biosphTargets)
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
