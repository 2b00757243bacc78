# biosph::physics: an interface target for now, so that the layout and the dependency direction
# of DESIGN.md exist from the start; its sources arrive with the issues that implement them
# (physics: fluid and solid stages; io: case files, HDF5/XDMF, checkpoints).
add_library(biosph_physics INTERFACE)
add_library(biosph::physics ALIAS biosph_physics)
set_target_properties(biosph_physics PROPERTIES EXPORT_NAME physics)
target_link_libraries(biosph_physics INTERFACE biosph::kernels)
install(TARGETS biosph_physics EXPORT biosphTargets)
