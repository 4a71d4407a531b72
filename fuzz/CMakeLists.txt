# libFuzzer targets: configure with -DFUZZ=ON -DCMAKE_CXX_COMPILER=clang++.
# See docs/RELIABILITY.md for how to run them.
function(sddpg_add_fuzzer name)
  add_executable(${name} ${name}.cc)
  target_link_libraries(${name} PRIVATE sddpg_loihi::formats)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
endfunction()
sddpg_add_fuzzer(fuzz_pickle)
sddpg_add_fuzzer(fuzz_torch_pt)
sddpg_add_fuzzer(fuzz_lnet)
sddpg_add_fuzzer(fuzz_traces)
sddpg_add_fuzzer(fuzz_nir)
sddpg_add_fuzzer(fuzz_events)
