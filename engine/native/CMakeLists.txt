# Native driver for rubble: runs a LIGGGHTS deck through the stock Debian libliggghts and adds
# Potyondy & Cundall parallel bonds through `fix external` (no LIGGGHTS rebuild).
cmake_minimum_required(VERSION 3.18)
project(rubble_native CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(MPI REQUIRED COMPONENTS CXX)

find_path(LIGGGHTS_INCLUDE_DIR lammps.h PATHS /usr/include/liggghts REQUIRED)
find_library(LIGGGHTS_LIBRARY NAMES liggghts REQUIRED)

add_executable(rubble-liggghts src/main.cpp src/parallel_bond.cpp)
target_include_directories(rubble-liggghts PRIVATE ${LIGGGHTS_INCLUDE_DIR} src)
target_link_libraries(rubble-liggghts PRIVATE ${LIGGGHTS_LIBRARY} MPI::MPI_CXX)
# Both owners of a bond (two MPI ranks) must compute bit-identical bond states, so the
# compiler may not contract a*b+c differently in different inlining contexts.
# -fno-math-errno lets sqrt compile to one instruction (no errno path); results are unchanged.
target_compile_options(rubble-liggghts PRIVATE -ffp-contract=off -fno-math-errno -Wall -Wextra -Wno-unused-parameter)

# Unit test of the per-bond kernel, independent of LIGGGHTS.
add_executable(bond-kernel-test src/bond_kernel_test.cpp)
target_include_directories(bond-kernel-test PRIVATE src)
target_compile_options(bond-kernel-test PRIVATE -ffp-contract=off)
enable_testing()
add_test(NAME bond_kernel COMMAND bond-kernel-test)
