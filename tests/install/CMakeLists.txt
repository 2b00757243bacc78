# A separate project that uses the *installed* biosph package, as a host code would.
# It is built without -march: the installed package must not need the consumer's flags to match.
cmake_minimum_required(VERSION 3.25)
project(biosph_install_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(biosph 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE biosph::kernels)
