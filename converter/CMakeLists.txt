# DNN-to-SNN conversion: AnnModel -> SanModel, calibrated by running the
# float reference, so it sits above the runtime.
sddpg_add_library(converter
  SOURCES convert.cc
  PUBLIC_DEPS sddpg_loihi::formats sddpg_loihi::runtime sddpg_loihi::x86_host
  PRIVATE_DEPS Eigen3::Eigen)
