# SDDPG_GTEST_SOURCE_DIR (the arm64 cross build sets it: the host's
# libgtest.a is x86-64) builds GoogleTest from source, here Debian's
# /usr/src/googletest, instead of using the installed libraries.
set(SDDPG_GTEST_SOURCE_DIR "" CACHE PATH "Build GoogleTest from these sources (e.g. /usr/src/googletest)")
if(SDDPG_GTEST_SOURCE_DIR)
  set(INSTALL_GTEST OFF CACHE BOOL "" FORCE)
  set(BUILD_GMOCK OFF CACHE BOOL "" FORCE)
  add_subdirectory(${SDDPG_GTEST_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/googletest EXCLUDE_FROM_ALL)
  # GCC 12 bug 105329 (see SDDPG_WARNINGS) in gtest.cc itself.
  target_compile_options(gtest PRIVATE $<$<AND:$<CXX_COMPILER_ID:GNU>,$<VERSION_LESS:$<CXX_COMPILER_VERSION>,13>>:-Wno-restrict>)
else()
  find_package(GTest REQUIRED)
endif()
include(GoogleTest)

# sddpg_add_test(name SOURCES ... DEPS ... [LABELS ...])
function(sddpg_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_compile_options(${name} PRIVATE ${SDDPG_WARNINGS})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE
    SDDPG_REFERENCE_DIR="${SDDPG_REFERENCE_DIR}"
    SDDPG_SHARED_REFERENCE_DIR="${SDDPG_SHARED_REFERENCE_DIR}"
    SDDPG_TEST_TMPDIR="${CMAKE_CURRENT_BINARY_DIR}/tmp")
  set(labels unit)
  if(ARG_LABELS)
    set(labels ${ARG_LABELS})
  endif()
  # The prefix keeps names unique when one source is built twice (a default
  # and a slow variant): CTest would otherwise keep only one of two tests
  # with the same name, and the default suite would silently lose it.
  gtest_discover_tests(${name} TEST_PREFIX "${name}." PROPERTIES LABELS "${labels}"
                       DISCOVERY_TIMEOUT 60)
endfunction()
file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/tmp)

# The tests of the libraries without HDF5, libzip or pickle code, linked
# against those libraries alone: they are also the suite of the runtime-only
# (arm64) build, which stops after them.
sddpg_add_test(status_test SOURCES status_test.cc file_util_test.cc reference_data_test.cc DEPS sddpg_loihi::base)
sddpg_add_test(loihi_model_test SOURCES loihi_arithmetic_test.cc loihi_arithmetic32_test.cc synapse_memory_test.cc
               energy_profile_test.cc DEPS sddpg_loihi::loihi_model)
# Every row of ../shared/reference/golden (nengo-loihi and Lava models).
sddpg_add_test(golden_vectors_test SOURCES golden_vectors_test.cc DEPS sddpg_loihi::loihi_model)
sddpg_add_test(lnet_test SOURCES lnet_test.cc DEPS sddpg_loihi::lnet_io)
sddpg_add_test(traces_test SOURCES traces_test.cc DEPS sddpg_loihi::traces_io)
sddpg_add_test(x86_host_test SOURCES x86_host_test.cc host_model_test.cc DEPS sddpg_loihi::x86_host)
sddpg_add_test(engine_test SOURCES engine_test.cc energy_report_test.cc alloc_counter.cc DEPS sddpg_loihi::runtime)
sddpg_add_test(engine_naive_reference_test SOURCES engine_naive_reference_test.cc DEPS sddpg_loihi::runtime)
sddpg_add_test(timing_model_test SOURCES timing_model_test.cc alloc_counter.cc DEPS sddpg_loihi::runtime)
sddpg_add_test(engine_parallel_test SOURCES engine_parallel_test.cc alloc_counter.cc
               DEPS sddpg_loihi::runtime)
# These tests replace the global operator new to count allocations; GCC 12
# then flags the library's own new/delete pairs as mismatched (a false
# positive: both sides are the replaced functions).
target_compile_options(engine_test PRIVATE -Wno-mismatched-new-delete)
target_compile_options(timing_model_test PRIVATE -Wno-mismatched-new-delete)
target_compile_options(engine_parallel_test PRIVATE -Wno-mismatched-new-delete)
sddpg_add_test(batch_engine_test SOURCES batch_engine_test.cc alloc_counter.cc DEPS sddpg_loihi::runtime)
sddpg_add_test(batch_controller_test SOURCES batch_controller_test.cc DEPS sddpg_loihi::runtime)
target_compile_options(batch_engine_test PRIVATE -Wno-mismatched-new-delete)
# The delivery kernels on every SIMD target the CPU runs (their header is
# private to the runtime, hence the include directory).
sddpg_add_test(simd_kernels_test SOURCES simd_kernels_test.cc DEPS sddpg_loihi::runtime)
target_include_directories(simd_kernels_test PRIVATE ${PROJECT_SOURCE_DIR}/runtime)
# `loihi-emu run`'s inference loop on the runtime alone (no CLI11, no file
# reader but lnet and CSV): tests/arm64_identical_test.sh compares its arm64
# outputs byte for byte with the x86 loihi-emu's.
add_executable(runtime_replay runtime_replay.cc)
target_compile_options(runtime_replay PRIVATE ${SDDPG_WARNINGS})
target_link_libraries(runtime_replay PRIVATE sddpg_loihi::runtime sddpg_loihi::lnet_io
                                             sddpg_loihi::traces_io)
if(SDDPG_RUNTIME_ONLY)
  # The x86 build to compare with (SDDPG_X86_BUILD_DIR: its sddpgc, nav-eval
  # and loihi-emu make the inputs and the expected outputs); the replay runs
  # through CMAKE_CROSSCOMPILING_EMULATOR (qemu-aarch64) when cross-compiling.
  # The kernels once per emulated CPU (qemu-user's QEMU_CPU): each must
  # offer exactly the Highway targets that CPU runs, and every one of them
  # must give the scalar sums: SVE2 at 128, 256, 512 (qemu's default) and
  # 2048-bit vectors, SVE without SVE2 (A64FX), NEON alone (Cortex-A72).
  if(CMAKE_CROSSCOMPILING AND CMAKE_SYSTEM_PROCESSOR STREQUAL "aarch64")
    foreach(variant IN ITEMS
            "sve2_128|max,sve-default-vector-length=16|SVE2_128,SVE2,SVE,NEON,SCALAR"
            "sve2_256|max,sve-default-vector-length=32|SVE_256,SVE2,SVE,NEON,SCALAR"
            "sve2_512|max|SVE2,SVE,NEON,SCALAR"
            "sve2_2048|max,sve-default-vector-length=256|SVE2,SVE,NEON,SCALAR"
            "a64fx|a64fx|SVE,NEON,SCALAR"
            "cortex_a72|cortex-a72|NEON,SCALAR")
      string(REPLACE "|" ";" parts "${variant}")
      list(GET parts 0 name)
      list(GET parts 1 cpu)
      list(GET parts 2 targets)
      add_test(NAME simd_kernels_qemu_${name} COMMAND simd_kernels_test)
      set_tests_properties(simd_kernels_qemu_${name} PROPERTIES LABELS unit TIMEOUT 300
                           ENVIRONMENT "QEMU_CPU=${cpu};SDDPG_EXPECT_SIMD_TARGETS=${targets}")
    endforeach()
  endif()
  set(SDDPG_X86_BUILD_DIR "" CACHE PATH "A native build of the whole project, for arm64_identical")
  if(SDDPG_X86_BUILD_DIR)
    add_test(NAME arm64_identical
             COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/arm64_identical_test.sh ${SDDPG_X86_BUILD_DIR}
                     ${CMAKE_CURRENT_BINARY_DIR}/arm64_identical ${CMAKE_CROSSCOMPILING_EMULATOR}
                     $<TARGET_FILE:runtime_replay>)
    set_tests_properties(arm64_identical PROPERTIES LABELS unit TIMEOUT 900 SKIP_RETURN_CODE 77
                         ENVIRONMENT "SDDPG_REFERENCE_DIR=${SDDPG_REFERENCE_DIR}")
  endif()
  return()
endif()

sddpg_add_test(pickle_test SOURCES pickle_test.cc pickle_numpy_test.cc pickle_torch_test.cc
               DEPS sddpg_loihi::formats)
# In CI (CI=true) a missing reference directory fails the run, naming the
# path; elsewhere it is a skip naming the path (tests/test_util.h).
add_test(NAME reference_missing_fails_in_ci
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/reference_missing_test.sh SDDPG_REFERENCE_DIR
                 $<TARGET_FILE:pickle_test> PickleReference.SddpgBiasPickle)
add_test(NAME shared_reference_missing_fails_in_ci
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/reference_missing_test.sh SDDPG_SHARED_REFERENCE_DIR
                 $<TARGET_FILE:status_test> ReferenceDataTest.NirSetIsPresent)
set_tests_properties(reference_missing_fails_in_ci shared_reference_missing_fails_in_ci
                     PROPERTIES LABELS unit TIMEOUT 60)
sddpg_add_test(checkpoint_test SOURCES sddpg_checkpoint_test.cc torch_pt_test.cc san_model_test.cc
               DEPS sddpg_loihi::formats PkgConfig::LIBZIP)
sddpg_add_test(float_reference_test SOURCES float_reference_test.cc DEPS sddpg_loihi::fidelity sddpg_loihi::formats)
sddpg_add_test(events_test SOURCES events_test.cc DEPS sddpg_loihi::formats)

# The installed package works for an out-of-tree CMake project. Only
# meaningful for a normal build: sanitizer and fuzz flags are not exported.
if(NOT SANITIZE AND NOT FUZZ)
  add_test(NAME install_consumer
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install_consumer_test.sh ${CMAKE_BINARY_DIR}
                   ${CMAKE_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/install_consumer)
  # No PASS_REGULAR_EXPRESSION: it would make CTest ignore the exit code; the
  # script checks the consumer's output and every step's exit code itself.
  set_tests_properties(install_consumer PROPERTIES LABELS "install" TIMEOUT 300)
endif()

# runtime_replay (the arm64 build's stand-in for `loihi-emu run`) writes the
# same bytes as loihi-emu natively, so that arm64_identical compares like with like.
add_test(NAME runtime_replay_matches_loihi_emu
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/arm64_identical_test.sh ${CMAKE_BINARY_DIR}
                 ${CMAKE_CURRENT_BINARY_DIR}/runtime_replay_matches $<TARGET_FILE:runtime_replay>)
set_tests_properties(runtime_replay_matches_loihi_emu PROPERTIES LABELS unit TIMEOUT 300
                     SKIP_RETURN_CODE 77 ENVIRONMENT "SDDPG_REFERENCE_DIR=${SDDPG_REFERENCE_DIR}")

# The folder graph of docs/ARCHITECTURE.md, declared in tests/layering.txt.
find_package(Python3 REQUIRED COMPONENTS Interpreter)
add_test(NAME layering COMMAND Python3::Interpreter ${CMAKE_CURRENT_SOURCE_DIR}/check_layering.py
                               ${CMAKE_SOURCE_DIR})
set_tests_properties(layering PROPERTIES LABELS "unit")

sddpg_add_test(sddpgc_cli_test SOURCES sddpgc_cli_test.cc DEPS sddpg_loihi::base)
target_compile_definitions(sddpgc_cli_test PRIVATE SDDPGC_PATH="$<TARGET_FILE:sddpgc>")
add_dependencies(sddpgc_cli_test sddpgc)

sddpg_add_test(compiler_test SOURCES compiler_test.cc DEPS sddpg_loihi::compiler sddpg_loihi::formats)

sddpg_add_test(controller_test SOURCES controller_test.cc alloc_counter.cc
               DEPS sddpg_loihi::fidelity sddpg_loihi::formats sddpg_loihi::compiler sddpg_loihi::formats)
# Counts allocations too (see engine_test above).
target_compile_options(controller_test PRIVATE -Wno-mismatched-new-delete)

sddpg_add_test(fidelity_test SOURCES fidelity_test.cc
               DEPS sddpg_loihi::fidelity sddpg_loihi::formats sddpg_loihi::compiler sddpg_loihi::formats sddpg_loihi::x86_host)
sddpg_add_test(fidelity_slow_test SOURCES fidelity_test.cc
               DEPS sddpg_loihi::fidelity sddpg_loihi::formats sddpg_loihi::compiler sddpg_loihi::formats sddpg_loihi::x86_host LABELS slow)
target_compile_definitions(fidelity_slow_test PRIVATE SDDPG_FIDELITY_SLOW=1)

sddpg_add_test(loihi_emu_cli_test SOURCES loihi_emu_cli_test.cc
               DEPS sddpg_loihi::fidelity sddpg_loihi::formats sddpg_loihi::compiler sddpg_loihi::formats nlohmann_json::nlohmann_json)
target_compile_definitions(loihi_emu_cli_test PRIVATE LOIHI_EMU_PATH="$<TARGET_FILE:loihi-emu>")
add_dependencies(loihi_emu_cli_test loihi-emu)

# loihi-emu --threads (default suite) and, with MPI, mpirun -np 2 (labels
# slow and mpi: the CI step `mpi` runs them, the step `slow` leaves them out).
sddpg_add_test(loihi_emu_scale_test SOURCES loihi_emu_scale_test.cc DEPS sddpg_loihi::base)
target_compile_definitions(loihi_emu_scale_test PRIVATE LOIHI_EMU_PATH="$<TARGET_FILE:loihi-emu>"
                           SDDPGC_PATH="$<TARGET_FILE:sddpgc>" SDDPG_SCALE_TEST_MPI=0
                           MPIRUN_PATH="mpirun")
add_dependencies(loihi_emu_scale_test loihi-emu sddpgc)
if(SDDPG_HAVE_MPI)
  # One CTest test for the three cases (gtest_discover_tests would split the
  # two labels): a failure names the case in its output.
  add_executable(loihi_emu_mpi_test loihi_emu_scale_test.cc)
  target_compile_options(loihi_emu_mpi_test PRIVATE ${SDDPG_WARNINGS})
  target_link_libraries(loihi_emu_mpi_test PRIVATE sddpg_loihi::base GTest::gtest GTest::gtest_main)
  target_include_directories(loihi_emu_mpi_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(loihi_emu_mpi_test PRIVATE
    SDDPG_REFERENCE_DIR="${SDDPG_REFERENCE_DIR}"
    SDDPG_SHARED_REFERENCE_DIR="${SDDPG_SHARED_REFERENCE_DIR}"
    SDDPG_TEST_TMPDIR="${CMAKE_CURRENT_BINARY_DIR}/tmp"
    LOIHI_EMU_PATH="$<TARGET_FILE:loihi-emu>" SDDPGC_PATH="$<TARGET_FILE:sddpgc>"
    SDDPG_SCALE_TEST_MPI=1 MPIRUN_PATH="${MPIEXEC_EXECUTABLE}")
  add_dependencies(loihi_emu_mpi_test loihi-emu sddpgc)
  add_test(NAME loihi_emu_mpi_test COMMAND loihi_emu_mpi_test)
  set_tests_properties(loihi_emu_mpi_test PROPERTIES LABELS "slow;mpi" TIMEOUT 600
                       WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  # nav-eval and sddpgc verify under mpirun -np 2 (issue 16 item 4).
  add_executable(nav_verify_mpi_test nav_verify_mpi_test.cc)
  target_compile_options(nav_verify_mpi_test PRIVATE ${SDDPG_WARNINGS})
  target_link_libraries(nav_verify_mpi_test PRIVATE sddpg_loihi::base GTest::gtest
                                                    GTest::gtest_main)
  target_include_directories(nav_verify_mpi_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(nav_verify_mpi_test PRIVATE
    SDDPG_REFERENCE_DIR="${SDDPG_REFERENCE_DIR}"
    SDDPG_SHARED_REFERENCE_DIR="${SDDPG_SHARED_REFERENCE_DIR}"
    SDDPG_TEST_TMPDIR="${CMAKE_CURRENT_BINARY_DIR}/tmp"
    NAV_EVAL_PATH="$<TARGET_FILE:nav-eval>" SDDPGC_PATH="$<TARGET_FILE:sddpgc>"
    MPIRUN_PATH="${MPIEXEC_EXECUTABLE}")
  add_dependencies(nav_verify_mpi_test nav-eval sddpgc)
  add_test(NAME nav_verify_mpi_test COMMAND nav_verify_mpi_test)
  set_tests_properties(nav_verify_mpi_test PROPERTIES LABELS "slow;mpi" TIMEOUT 600
                       WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
endif()

sddpg_add_test(nav_test SOURCES nav_world_test.cc nav_lidar_test.cc nav_robot_test.cc
               DEPS sddpg_loihi::nav sddpg_loihi::formats)
sddpg_add_test(nav_eval_test SOURCES nav_eval_test.cc
               DEPS sddpg_loihi::nav sddpg_loihi::compiler sddpg_loihi::formats nlohmann_json::nlohmann_json)
target_compile_definitions(nav_eval_test PRIVATE NAV_EVAL_PATH="$<TARGET_FILE:nav-eval>")
add_dependencies(nav_eval_test nav-eval)
# nav-eval --threads 2 against --threads 1: a short default and the 200
# episodes of issue 16 (slow).
foreach(variant IN ITEMS default slow)
  if(variant STREQUAL "default")
    set(target nav_eval_threads_test)
    set(episodes 12)
    set(max_steps 150)
    set(labels unit)
  else()
    set(target nav_eval_threads_slow_test)
    set(episodes 200)
    set(max_steps 1000)
    set(labels slow)
  endif()
  sddpg_add_test(${target} SOURCES nav_eval_threads_test.cc
                 DEPS sddpg_loihi::formats sddpg_loihi::compiler LABELS ${labels})
  target_compile_definitions(${target} PRIVATE NAV_EVAL_PATH="$<TARGET_FILE:nav-eval>"
                             NAV_EVAL_THREADS_EPISODES=${episodes}
                             NAV_EVAL_THREADS_MAX_STEPS=${max_steps})
  add_dependencies(${target} nav-eval)
endforeach()

sddpg_add_test(ann_executor_test SOURCES ann_executor_test.cc DEPS sddpg_loihi::fidelity sddpg_loihi::formats)
sddpg_add_test(nir_test SOURCES nir_test.cc DEPS sddpg_loihi::compiler sddpg_loihi::formats hdf5::hdf5)
sddpg_add_test(recurrent_test SOURCES recurrent_test.cc
               DEPS sddpg_loihi::fidelity sddpg_loihi::formats sddpg_loihi::compiler sddpg_loihi::formats sddpg_loihi::x86_host)

sddpg_add_test(trainer_test SOURCES trainer_networks_test.cc trainer_resume_test.cc
               trainer_pickle_writer_test.cc DEPS sddpg_loihi::trainer sddpg_loihi::formats)

sddpg_add_test(verify_test SOURCES verify_test.cc DEPS sddpg_loihi::fidelity sddpg_loihi::formats sddpg_loihi::compiler sddpg_loihi::formats
               nlohmann_json::nlohmann_json)
target_compile_definitions(verify_test PRIVATE SDDPGC_PATH="$<TARGET_FILE:sddpgc>"
                           NAV_EVAL_PATH="$<TARGET_FILE:nav-eval>")
add_dependencies(verify_test sddpgc nav-eval)
sddpg_add_test(verify_slow_test SOURCES verify_test.cc
               DEPS sddpg_loihi::fidelity sddpg_loihi::formats sddpg_loihi::compiler sddpg_loihi::formats nlohmann_json::nlohmann_json
               LABELS slow)
target_compile_definitions(verify_slow_test PRIVATE SDDPG_VERIFY_SLOW SDDPGC_PATH="$<TARGET_FILE:sddpgc>"
                           NAV_EVAL_PATH="$<TARGET_FILE:nav-eval>")
add_dependencies(verify_slow_test sddpgc nav-eval)
sddpg_add_test(verify_threads_test SOURCES verify_threads_test.cc
               DEPS sddpg_loihi::fidelity sddpg_loihi::formats sddpg_loihi::compiler)
sddpg_add_test(trainer_cli_test SOURCES trainer_cli_test.cc DEPS sddpg_loihi::formats)
target_compile_definitions(trainer_cli_test PRIVATE SDDPG_TRAIN_PATH="$<TARGET_FILE:sddpg-train>")
add_dependencies(trainer_cli_test sddpg-train)

sddpg_add_test(converter_test SOURCES converter_test.cc
               DEPS sddpg_loihi::converter sddpg_loihi::formats nlohmann_json::nlohmann_json)
target_compile_definitions(converter_test PRIVATE SDDPGC_PATH="$<TARGET_FILE:sddpgc>")
add_dependencies(converter_test sddpgc)

sddpg_add_test(nir_isolated_test SOURCES nir_isolated_test.cc DEPS sddpg_loihi::formats)
sddpg_add_test(nir_readout_test SOURCES nir_readout_test.cc
               DEPS sddpg_loihi::fidelity sddpg_loihi::formats sddpg_loihi::compiler sddpg_loihi::x86_host hdf5::hdf5)

# The HTML run report: the writer and the trace, then the page in headless
# Chromium (skipped with a message where Chromium is absent, a failure when
# CI=true). The browser test runs the quick start's pipeline on the project's
# own T = 5 SAN.
sddpg_add_test(html_report_test SOURCES html_report_test.cc alloc_counter.cc
               DEPS sddpg_loihi::runtime sddpg_loihi::compiler nlohmann_json::nlohmann_json)
target_compile_options(html_report_test PRIVATE -Wno-mismatched-new-delete)
sddpg_add_test(html_browser_test SOURCES html_browser_test.cc
               DEPS sddpg_loihi::base nlohmann_json::nlohmann_json)
target_compile_definitions(html_browser_test PRIVATE
  LOIHI_EMU_PATH="$<TARGET_FILE:loihi-emu>" SDDPGC_PATH="$<TARGET_FILE:sddpgc>"
  NAV_EVAL_PATH="$<TARGET_FILE:nav-eval>"
  SDDPG_MODELS_DIR="${PROJECT_SOURCE_DIR}/examples/models")
add_dependencies(html_browser_test loihi-emu sddpgc nav-eval)
sddpg_add_test(placement_encoding_test SOURCES placement_encoding_test.cc
               DEPS sddpg_loihi::fidelity sddpg_loihi::formats sddpg_loihi::compiler sddpg_loihi::x86_host)
# --events samples of different T (EVENTS.csv's ragged form), by hand.
sddpg_add_test(event_lengths_test SOURCES event_lengths_test.cc
               DEPS sddpg_loihi::fidelity sddpg_loihi::formats sddpg_loihi::compiler sddpg_loihi::x86_host hdf5::hdf5)
# The NIR paper's graphs and the NIR operators beyond a dense chain; the slow
# variant runs the 200-stream acceptance figures (Braille, CNN).
sddpg_add_test(nir_networks_test SOURCES nir_networks_test.cc
               DEPS sddpg_loihi::fidelity sddpg_loihi::formats sddpg_loihi::compiler sddpg_loihi::x86_host hdf5::hdf5)
sddpg_add_test(nir_networks_slow_test SOURCES nir_networks_test.cc
               DEPS sddpg_loihi::fidelity sddpg_loihi::formats sddpg_loihi::compiler sddpg_loihi::x86_host hdf5::hdf5
               LABELS slow)
# Its CNN streams come from scripts/nir_events.py (numpy): the interpreter the
# Python module is built for, /usr/bin/python3 unless configured (a pyenv
# python3 on PATH may lack numpy).
set(SDDPG_EVENTS_PYTHON "${SDDPG_PYTHON}")
if(NOT SDDPG_EVENTS_PYTHON)
  set(SDDPG_EVENTS_PYTHON /usr/bin/python3)
endif()
target_compile_definitions(nir_networks_slow_test PRIVATE SDDPG_NIR_SLOW=1
  SDDPG_EVENTS_PYTHON="${SDDPG_EVENTS_PYTHON}"
  SDDPG_EVENTS_SCRIPT="${PROJECT_SOURCE_DIR}/scripts/nir_events.py")
# Convolutions as population axons with shared tables (--conv shared) against
# the folded dense program (issue 15).
sddpg_add_test(conv_population_test SOURCES conv_population_test.cc alloc_counter.cc
               DEPS sddpg_loihi::fidelity sddpg_loihi::formats sddpg_loihi::compiler hdf5::hdf5)
sddpg_add_test(conv_population_slow_test SOURCES conv_population_test.cc alloc_counter.cc
               DEPS sddpg_loihi::fidelity sddpg_loihi::formats sddpg_loihi::compiler hdf5::hdf5
               LABELS slow)
target_compile_definitions(conv_population_slow_test PRIVATE SDDPG_CONV_SLOW=1)

# NIR Delay nodes on Loihi's synaptic delays (issue 15): import, float and
# integer references, compile, lnet schema 4, emulator ring, export.
sddpg_add_test(nir_delay_test SOURCES nir_delay_test.cc alloc_counter.cc
               DEPS sddpg_loihi::fidelity sddpg_loihi::formats sddpg_loihi::compiler
                    sddpg_loihi::runtime sddpg_loihi::x86_host hdf5::hdf5)
