# biosph::io: an interface target for now, so that the layout and the dependency direction
# of DESIGN.md exist from the start; its sources arrive with the issues that implement them
# (physics: fluid and solid stages; io: case files, HDF5/XDMF, checkpoints).
add_library(biosph_io INTERFACE)
add_library(biosph::io ALIAS biosph_io)
set_target_properties(biosph_io PROPERTIES EXPORT_NAME io)
target_link_libraries(biosph_io INTERFACE biosph::physics)
install(TARGETS biosph_io EXPORT biosphTargets)
