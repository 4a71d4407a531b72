# Google Benchmark programs (Release builds); results go to docs/PERFORMANCE.md.
find_package(benchmark REQUIRED)

add_executable(engine_bench engine_bench.cc)
target_compile_options(engine_bench PRIVATE ${SDDPG_WARNINGS})
target_link_libraries(engine_bench PRIVATE benchmark::benchmark sddpg_loihi::runtime)
