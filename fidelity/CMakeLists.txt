# The yardsticks above the compiler and the runtime: the float and
# dequantized reference executors, the DDPG actor (ANN executor), the
# program's layers read back from its cores, and verify (with its CLI).
sddpg_add_library(fidelity
  SOURCES float_reference.cc ann_executor.cc dequantize.cc program_layers.cc verify.cc event_verify.cc
  PUBLIC_DEPS sddpg_loihi::ir sddpg_loihi::loihi_model sddpg_loihi::x86_host sddpg_loihi::runtime
              sddpg_loihi::compiler
  PRIVATE_DEPS Eigen3::Eigen nlohmann_json::nlohmann_json)

# `sddpgc verify`.
sddpg_add_library(fidelity_cli
  SOURCES verify_cli.cc
  PUBLIC_DEPS sddpg_loihi::fidelity sddpg_loihi::formats sddpg_loihi::formats_cli CLI11::CLI11
  PRIVATE_DEPS nlohmann_json::nlohmann_json)
