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

# The vectorized bond batch: a baseline build, and on x86-64 with GCC an AVX2 + FMA build
# (x86-64-v3) and an AVX-512 build (x86-64-v4), one of them picked at run time for the CPU (the
# default build stays portable; see bond_batch_dispatch.cpp). -mtune=generic: GCC 12 vectorizes this
# loop with the generic cost model only. The FMA builds use explicit fused multiply-adds
# (__builtin_fma), the baseline build has none, so the builds differ in the last bits;
# -ffp-contract=off stays, so that every bond gets the same bits in every lane (MPI runs = serial).
# The AVX2 build takes 1/sqrt and 1/x from the divider (RUBBLE_BATCH_HW_DIV) and is scheduled
# before register allocation (-fschedule-insns -fsched-pressure): each measured faster on AMD Zen 1
# (docs/native.md); the AVX-512 build keeps what was measured on Intel and Zen 5.
option(RUBBLE_AVX512_BATCH "also build the AVX-512 bond batch (x86-64, GCC)" ON)
option(RUBBLE_AVX2_BATCH "also build the AVX2 + FMA bond batch (x86-64, GCC)" ON)
# The contact batch's selects (contact_batch.cpp) are if-converted only when the compiler may
# ignore floating-point traps; that changes no value.
set_source_files_properties(src/contact_batch.cpp PROPERTIES COMPILE_OPTIONS -fno-trapping-math)
add_library(rubble-batch OBJECT src/bond_batch.cpp src/contact_batch.cpp src/bond_batch_dispatch.cpp)
target_include_directories(rubble-batch PRIVATE src)
target_compile_options(rubble-batch PRIVATE ${RUBBLE_FP_FLAGS} -fopenmp-simd -Wall -Wextra)
set(RUBBLE_BATCH_OBJECTS $<TARGET_OBJECTS:rubble-batch>)
set(RUBBLE_X86_GCC OFF)
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64" AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  set(RUBBLE_X86_GCC ON)
endif()
# rubble_batch_build(<isa> <flags>...): bond_batch.cpp and contact_batch.cpp once more as
# bond_batch_<isa> and contact_batch_<isa>.
function(rubble_batch_build isa)
  add_library(rubble-batch-${isa} OBJECT src/bond_batch.cpp src/contact_batch.cpp)
  target_include_directories(rubble-batch-${isa} PRIVATE src)
  target_compile_definitions(rubble-batch-${isa} PRIVATE RUBBLE_BATCH_FN=bond_batch_${isa}
                             RUBBLE_CONTACT_FN=contact_batch_${isa} RUBBLE_CONTACT_BLOCK_FN=contact_block_${isa})
  target_compile_options(rubble-batch-${isa} PRIVATE ${RUBBLE_FP_FLAGS} -fopenmp-simd -mtune=generic -Wall -Wextra
                         ${ARGN})
  string(TOUPPER ${isa} ISA)
  target_compile_definitions(rubble-batch PRIVATE RUBBLE_HAVE_${ISA}_BATCH)
  set(RUBBLE_BATCH_OBJECTS ${RUBBLE_BATCH_OBJECTS} $<TARGET_OBJECTS:rubble-batch-${isa}> PARENT_SCOPE)
endfunction()
if(RUBBLE_AVX512_BATCH AND RUBBLE_X86_GCC)
  rubble_batch_build(avx512 -march=x86-64-v4)
endif()
if(RUBBLE_AVX2_BATCH AND RUBBLE_X86_GCC)
  rubble_batch_build(avx2 -march=x86-64-v3 -DRUBBLE_BATCH_HW_DIV -fschedule-insns -fsched-pressure)
endif()

# The bond model: parallel_bond.cpp orchestrates, the other files are its parts (parallel_bond.h).
add_executable(rubble-liggghts src/main.cpp src/parallel_bond.cpp src/bond_options.cpp src/bond_formation.cpp
               src/bond_list.cpp src/bonded_contacts.cpp src/load_sums.cpp src/row_sync.cpp src/bond_outputs.cpp
               src/water_drag.cpp src/fix_styles.cpp ${RUBBLE_BATCH_OBJECTS})
target_include_directories(rubble-liggghts PRIVATE ${LIGGGHTS_INCLUDE_DIR} src)
target_link_libraries(rubble-liggghts PRIVATE ${LIGGGHTS_LIBRARY} MPI::MPI_CXX)
target_compile_options(rubble-liggghts PRIVATE ${RUBBLE_FP_FLAGS} -Wall -Wextra -Wno-unused-parameter)

# Unit test of the per-bond kernel, independent of LIGGGHTS.
add_executable(bond-kernel-test src/bond_kernel_test.cpp ${RUBBLE_BATCH_OBJECTS})
target_include_directories(bond-kernel-test PRIVATE src)
target_compile_options(bond-kernel-test PRIVATE ${RUBBLE_FP_FLAGS})
enable_testing()
add_test(NAME bond_kernel COMMAND bond-kernel-test)
