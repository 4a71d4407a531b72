# DNN-to-SNN conversion of a ReLU/sigmoid actor, judged on the float
# reference (fidelity/).
sddpg_add_library(converter
  SOURCES convert.cc
  PUBLIC_DEPS sddpg_loihi::ir sddpg_loihi::fidelity sddpg_loihi::x86_host
  PRIVATE_DEPS Eigen3::Eigen)

# `sddpgc convert`.
sddpg_add_library(converter_cli
  SOURCES convert_cli.cc
  PUBLIC_DEPS sddpg_loihi::converter sddpg_loihi::compiler sddpg_loihi::formats CLI11::CLI11)
