# Google Benchmark programs (Release builds); results go to docs/PERFORMANCE.md.
find_package(benchmark REQUIRED)

# sddpg_add_bench(name DEPS ...): bench/<name>.cc, warnings on, and the
# reference-data folders available as SDDPG_REFERENCE_DIR and SDDPG_SHARED_REFERENCE_DIR.
function(sddpg_add_bench name)
  cmake_parse_arguments(ARG "" "" "DEPS" ${ARGN})
  add_executable(${name} ${name}.cc)
  target_compile_options(${name} PRIVATE ${SDDPG_WARNINGS})
  target_compile_definitions(${name} PRIVATE SDDPG_REFERENCE_DIR="${SDDPG_REFERENCE_DIR}"
                             SDDPG_SHARED_REFERENCE_DIR="${SDDPG_SHARED_REFERENCE_DIR}")
  target_link_libraries(${name} PRIVATE ${ARG_DEPS})
endfunction()

sddpg_add_bench(engine_bench DEPS benchmark::benchmark sddpg_loihi::fidelity sddpg_loihi::formats)
sddpg_add_bench(timing_bench DEPS benchmark::benchmark sddpg_loihi::fidelity sddpg_loihi::formats)
sddpg_add_bench(full_chip_bench DEPS benchmark::benchmark sddpg_loihi::fidelity sddpg_loihi::compiler
                sddpg_loihi::formats)
# A plain program (it runs under mpirun): bench/scaling/run.sh drives it.
sddpg_add_bench(scaling_bench DEPS sddpg_loihi::runtime)
if(SDDPG_HAVE_MPI)
  target_link_libraries(scaling_bench PRIVATE sddpg_loihi::runtime_mpi)
  target_compile_definitions(scaling_bench PRIVATE SDDPG_HAVE_MPI=1)
endif()
sddpg_add_bench(ddpg_bench DEPS benchmark::benchmark sddpg_loihi::fidelity sddpg_loihi::formats)
sddpg_add_bench(compile_bench DEPS benchmark::benchmark sddpg_loihi::compiler sddpg_loihi::formats)
sddpg_add_bench(lidar_bench DEPS benchmark::benchmark sddpg_loihi::nav sddpg_loihi::formats)
# Plain programs (percentiles and a calibration fit, not Google Benchmark).
sddpg_add_bench(controller_bench DEPS sddpg_loihi::fidelity sddpg_loihi::formats sddpg_loihi::compiler sddpg_loihi::formats)
sddpg_add_bench(calibrate_host DEPS sddpg_loihi::fidelity sddpg_loihi::formats sddpg_loihi::compiler sddpg_loihi::formats)
