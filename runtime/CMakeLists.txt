sddpg_add_library(runtime
  SOURCES float_reference.cc engine.cc energy_report.cc synthetic_program.cc
  PUBLIC_DEPS sddpg_loihi::formats sddpg_loihi::loihi_model
  PRIVATE_DEPS Eigen3::Eigen)
