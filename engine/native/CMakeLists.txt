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

# Both owners of a bond (two MPI ranks) must compute bit-identical bond states, so the
# compiler may not contract a*b+c differently in different inlining contexts.
# -fno-math-errno lets sqrt compile to one instruction (no errno path); results are unchanged.
set(RUBBLE_FP_FLAGS -ffp-contract=off -fno-math-errno)

# The vectorized bond batch: a baseline build, and on x86-64 with GCC an AVX-512 build picked at
# run time when the CPU has AVX-512 (the default build stays portable). -mtune=generic: GCC 12
# vectorizes this loop with the generic cost model only. The AVX-512 build uses explicit fused
# multiply-adds (__builtin_fma), the baseline build has none, so the two differ in the last bits;
# -ffp-contract=off stays, so that every bond gets the same bits in every lane (MPI runs = serial).
option(RUBBLE_AVX512_BATCH "also build the AVX-512 bond batch (x86-64, GCC)" ON)
add_library(rubble-batch OBJECT src/bond_batch.cpp src/bond_batch_dispatch.cpp)
target_include_directories(rubble-batch PRIVATE src)
target_compile_options(rubble-batch PRIVATE ${RUBBLE_FP_FLAGS} -fopenmp-simd -Wall -Wextra)
if(RUBBLE_AVX512_BATCH AND CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64" AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  add_library(rubble-batch-avx512 OBJECT src/bond_batch.cpp)
  target_include_directories(rubble-batch-avx512 PRIVATE src)
  target_compile_definitions(rubble-batch-avx512 PRIVATE RUBBLE_BATCH_FN=bond_batch_avx512)
  target_compile_options(rubble-batch-avx512 PRIVATE ${RUBBLE_FP_FLAGS} -fopenmp-simd -march=x86-64-v4
                         -mtune=generic -Wall -Wextra)
  target_compile_definitions(rubble-batch PRIVATE RUBBLE_HAVE_AVX512_BATCH)
  set(RUBBLE_BATCH_OBJECTS $<TARGET_OBJECTS:rubble-batch> $<TARGET_OBJECTS:rubble-batch-avx512>)
else()
  set(RUBBLE_BATCH_OBJECTS $<TARGET_OBJECTS:rubble-batch>)
endif()

add_executable(rubble-liggghts src/main.cpp src/parallel_bond.cpp src/water_drag.cpp src/fix_styles.cpp ${RUBBLE_BATCH_OBJECTS})
target_include_directories(rubble-liggghts PRIVATE ${LIGGGHTS_INCLUDE_DIR} src)
target_link_libraries(rubble-liggghts PRIVATE ${LIGGGHTS_LIBRARY} MPI::MPI_CXX)
target_compile_options(rubble-liggghts PRIVATE ${RUBBLE_FP_FLAGS} -Wall -Wextra -Wno-unused-parameter)

# Unit test of the per-bond kernel, independent of LIGGGHTS.
add_executable(bond-kernel-test src/bond_kernel_test.cpp ${RUBBLE_BATCH_OBJECTS})
target_include_directories(bond-kernel-test PRIVATE src)
target_compile_options(bond-kernel-test PRIVATE ${RUBBLE_FP_FLAGS})
enable_testing()
add_test(NAME bond_kernel COMMAND bond-kernel-test)
