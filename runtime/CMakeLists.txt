sddpg_add_library(runtime
  SOURCES float_reference.cc
  PUBLIC_DEPS sddpg_loihi::formats sddpg_loihi::loihi_model
  PRIVATE_DEPS Eigen3::Eigen)
