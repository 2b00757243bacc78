# biosph::physics: stages and per-pair laws of MODEL.md. No TBB, no I/O. The pair passes are
# compiled here, once, with the build's instruction set.
add_library(biosph_physics src/fluid.cpp src/interface.cpp src/nutrient.cpp src/nutrient_solve.cpp
                           src/schema.cpp src/solid.cpp src/surface.cpp src/surface_alpha.cpp
                           src/total_lagrangian.cpp)
add_library(biosph::physics ALIAS biosph_physics)
set_target_properties(biosph_physics PROPERTIES EXPORT_NAME physics OUTPUT_NAME biosph_physics
                                                POSITION_INDEPENDENT_CODE ON)
target_include_directories(biosph_physics PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
# CGAL: the alpha shapes of src/surface_alpha.cpp only, private as Eigen is.
target_link_libraries(biosph_physics PUBLIC biosph::kernels PRIVATE Eigen3::Eigen CGAL::CGAL)
install(TARGETS biosph_physics EXPORT biosphTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
