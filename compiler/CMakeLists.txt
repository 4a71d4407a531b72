# sddpgc's compiler: SanModel -> Program (quantize, lower, partition, place,
# route, schedule) and the compile report. The inspect subcommands, which read
# checkpoints and lnet files, are a separate target so the compiler library
# itself reads no file.
sddpg_add_library(compiler
  SOURCES quantize.cc layout.cc population_axons.cc compile.cc report.cc program_summary.cc
  PUBLIC_DEPS sddpg_loihi::ir sddpg_loihi::loihi_model sddpg_loihi::x86_host
  PRIVATE_DEPS nlohmann_json::nlohmann_json)

# `sddpgc inspect`.
sddpg_add_library(compiler_cli
  SOURCES inspect_cli.cc lnet_inspect_cli.cc
  PUBLIC_DEPS sddpg_loihi::compiler sddpg_loihi::formats
  PRIVATE_DEPS nlohmann_json::nlohmann_json)
