cmake_minimum_required(VERSION 3.25)
project(sddpg_loihi VERSION 0.1.0 DESCRIPTION "Spiking DDPG on an emulated Loihi" LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(FUZZ "Build libFuzzer targets (needs clang)" OFF)
option(SDDPG_BUILD_TESTS "Build the GoogleTest suite" ON)
option(SDDPG_BUILD_BENCH "Build the Google Benchmark programs" ON)
set(SDDPG_SHARED_REFERENCE_DIR "${CMAKE_CURRENT_SOURCE_DIR}/../shared/reference"
    CACHE PATH "Third-party reference data: sddpg/, nir/, golden/ (read at test time, never copied)")
option(SDDPG_BUILD_PYTHON "Build the sddpg_loihi Python module (pybind11, system Python 3.11)" ON)
set(SDDPG_REFERENCE_DIR "${SDDPG_SHARED_REFERENCE_DIR}/sddpg"
    CACHE PATH "Third-party SDDPG reference data (read at test time, never copied)")

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

# SDDPG_RUNTIME_ONLY: only base, loihi_model, ir, lnet_io, traces_io, x86_host
# and runtime with their tests, none of which needs HDF5, libzip, Eigen or
# pickle code: the arm64 cross build (cmake/toolchain-aarch64.cmake,
# docs/RELIABILITY.md "arm64") and any embedded target like it.
option(SDDPG_RUNTIME_ONLY "Build only the runtime and the libraries below it, with their tests" OFF)

# Every dependency is a Debian 12 package (see scripts/setup); nothing is vendored.
if(SDDPG_RUNTIME_ONLY)
  include(cmake/runtime_only_deps.cmake)
else()
  find_package(FlatBuffers 2.0 REQUIRED CONFIG)
  # libzip through pkg-config: Debian's libzip CMake config names the zipcmp/
  # zipmerge/ziptool programs, which live in other packages and break find_package.
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(LIBZIP REQUIRED IMPORTED_TARGET GLOBAL libzip)
  find_package(Eigen3 3.4 REQUIRED NO_MODULE)
  find_package(CLI11 2.1 REQUIRED CONFIG)
  find_package(nlohmann_json 3.11 REQUIRED CONFIG)
  find_package(tinyxml2 REQUIRED CONFIG)
  find_package(HDF5 1.10 REQUIRED COMPONENTS C)
  find_package(hwy REQUIRED CONFIG)
  # Open MPI (Debian libopenmpi-dev) is optional: without it the tools run
  # threads only. -DSDDPG_WITH_MPI=OFF builds without it even when installed.
  option(SDDPG_WITH_MPI "Build the MPI distribution context when MPI is found" ON)
  set(SDDPG_HAVE_MPI OFF)
  if(SDDPG_WITH_MPI)
    find_package(MPI COMPONENTS CXX QUIET)
    if(MPI_CXX_FOUND)
      set(SDDPG_HAVE_MPI ON)
    endif()
  endif()
  message(STATUS "sddpg: MPI distribution ${SDDPG_HAVE_MPI}")
  if(NOT TARGET flatbuffers::flatc)
    message(FATAL_ERROR "flatc not found: install the Debian package flatbuffers-compiler")
  endif()
endif()

# No fused multiply-add contraction: GCC contracts a * b + c into one FMA by
# default wherever the target has it (every arm64, x86-64 only in the
# x86-64-v4 clones), which rounds once instead of twice and changes the last
# bit of the energy and wheel-speed doubles. Off, every architecture and
# every SIMD clone gives the same bits (tests/arm64_identical_test.sh).
add_compile_options($<$<COMPILE_LANG_AND_ID:CXX,GNU,Clang>:-ffp-contract=off>
                    $<$<COMPILE_LANG_AND_ID:C,GNU,Clang>:-ffp-contract=off>)

if(SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "-DFUZZ=ON needs clang: configure with -DCMAKE_CXX_COMPILER=clang++")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# GCC 12 at -O2/-O3 reports -Wrestrict on ordinary std::string concatenation
# inside libstdc++ (GCC bug 105329, fixed in 13); it is off for GCC < 13 only.
set(SDDPG_WARNINGS -Wall -Wextra -Wpedantic -Wno-missing-field-initializers
    $<$<CXX_COMPILER_ID:GNU>:-Wshadow=local>
    $<$<AND:$<CXX_COMPILER_ID:GNU>,$<VERSION_LESS:$<CXX_COMPILER_VERSION>,13>>:-Wno-restrict>)

# sddpg_add_library(name SOURCES ... PUBLIC_DEPS ... PRIVATE_DEPS ...)
# One library per stage; public headers live in <stage>/include/sddpg/<stage>/.
function(sddpg_add_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(sddpg_${name} STATIC ${ARG_SOURCES})
  add_library(sddpg_loihi::${name} ALIAS sddpg_${name})
  set_target_properties(sddpg_${name} PROPERTIES EXPORT_NAME ${name} OUTPUT_NAME sddpg_${name}
                                                 POSITION_INDEPENDENT_CODE ON)
  target_include_directories(sddpg_${name} PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_compile_options(sddpg_${name} PRIVATE ${SDDPG_WARNINGS})
  target_link_libraries(sddpg_${name} PUBLIC ${ARG_PUBLIC_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  install(TARGETS sddpg_${name} EXPORT sddpg_loihiTargets
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
endfunction()

function(sddpg_add_tool name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_compile_options(${name} PRIVATE ${SDDPG_WARNINGS})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS})
  install(TARGETS ${name} EXPORT sddpg_loihiTargets RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endfunction()

# In data-flow order; docs/ARCHITECTURE.md draws the graph and
# tests/layering.txt declares which folder may use which.
add_subdirectory(base)
add_subdirectory(loihi_model)
add_subdirectory(ir)
add_subdirectory(formats)
add_subdirectory(x86_host)
add_subdirectory(runtime)
if(SDDPG_RUNTIME_ONLY)
  if(SDDPG_BUILD_TESTS)
    enable_testing()
    add_subdirectory(tests)
  endif()
  return()
endif()
add_subdirectory(compiler)
add_subdirectory(fidelity)
add_subdirectory(converter)
add_subdirectory(sim)
add_subdirectory(examples)
add_subdirectory(trainer)
add_subdirectory(tools)
if(FUZZ)
  add_subdirectory(fuzz)
endif()
if(SDDPG_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(SDDPG_BUILD_BENCH)
  add_subdirectory(bench)
endif()
# A sanitized extension cannot load into the unsanitized system python.
if(SDDPG_BUILD_PYTHON AND NOT FUZZ AND NOT SANITIZE)
  add_subdirectory(python)
endif()

install(EXPORT sddpg_loihiTargets NAMESPACE sddpg_loihi::
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/sddpg_loihi)
configure_package_config_file(cmake/sddpg_loihiConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/sddpg_loihiConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/sddpg_loihi)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/sddpg_loihiConfigVersion.cmake
  COMPATIBILITY SameMajorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/sddpg_loihiConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/sddpg_loihiConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/sddpg_loihi)
