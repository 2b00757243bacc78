# biosph::graph: the only part that knows oneTBB. The parallel cell-block loops, the stage flow
# graph (pipeline), the integrator, the time loop (scheduler) and the model built from physics
# modules (docs/graph.md).
add_library(biosph_graph src/parallel.cpp)
add_library(biosph::graph ALIAS biosph_graph)
set_target_properties(biosph_graph PROPERTIES EXPORT_NAME graph OUTPUT_NAME biosph_graph
                                              POSITION_INDEPENDENT_CODE ON)
target_include_directories(biosph_graph PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(biosph_graph PUBLIC biosph::physics TBB::tbb)

install(TARGETS biosph_graph EXPORT biosphTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
