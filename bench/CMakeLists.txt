# Google Benchmark programs (Release builds); results go to docs/PERFORMANCE.md.
find_package(benchmark REQUIRED)
