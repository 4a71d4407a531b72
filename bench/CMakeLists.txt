# Google Benchmark programs (Release builds); results go to docs/PERFORMANCE.md.
find_package(benchmark REQUIRED)

add_executable(engine_bench engine_bench.cc)
target_compile_options(engine_bench PRIVATE ${SDDPG_WARNINGS})
target_link_libraries(engine_bench PRIVATE benchmark::benchmark sddpg_loihi::runtime)

add_executable(compile_bench compile_bench.cc)
target_compile_options(compile_bench PRIVATE ${SDDPG_WARNINGS})
target_compile_definitions(compile_bench PRIVATE SDDPG_REFERENCE_DIR="${SDDPG_REFERENCE_DIR}")
target_link_libraries(compile_bench PRIVATE benchmark::benchmark sddpg_loihi::compiler)

add_executable(timing_bench timing_bench.cc)
target_compile_options(timing_bench PRIVATE ${SDDPG_WARNINGS})
target_link_libraries(timing_bench PRIVATE benchmark::benchmark sddpg_loihi::runtime)

add_executable(controller_bench controller_bench.cc)
target_compile_options(controller_bench PRIVATE ${SDDPG_WARNINGS})
target_compile_definitions(controller_bench PRIVATE SDDPG_REFERENCE_DIR="${SDDPG_REFERENCE_DIR}")
target_link_libraries(controller_bench PRIVATE sddpg_loihi::runtime sddpg_loihi::compiler)

add_executable(calibrate_host calibrate_host.cc)
target_compile_options(calibrate_host PRIVATE ${SDDPG_WARNINGS})
target_compile_definitions(calibrate_host PRIVATE SDDPG_REFERENCE_DIR="${SDDPG_REFERENCE_DIR}")
target_link_libraries(calibrate_host PRIVATE sddpg_loihi::runtime sddpg_loihi::compiler)

add_executable(lidar_bench lidar_bench.cc)
target_compile_options(lidar_bench PRIVATE ${SDDPG_WARNINGS})
target_compile_definitions(lidar_bench PRIVATE SDDPG_REFERENCE_DIR="${SDDPG_REFERENCE_DIR}")
target_link_libraries(lidar_bench PRIVATE benchmark::benchmark sddpg_loihi::nav)

add_executable(full_chip_bench full_chip_bench.cc)
target_compile_options(full_chip_bench PRIVATE ${SDDPG_WARNINGS})
target_link_libraries(full_chip_bench PRIVATE benchmark::benchmark sddpg_loihi::runtime)

add_executable(ddpg_bench ddpg_bench.cc)
target_compile_options(ddpg_bench PRIVATE ${SDDPG_WARNINGS})
target_compile_definitions(ddpg_bench PRIVATE SDDPG_REFERENCE_DIR="${SDDPG_REFERENCE_DIR}")
target_link_libraries(ddpg_bench PRIVATE benchmark::benchmark sddpg_loihi::runtime)
