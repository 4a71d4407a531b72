sddpg_add_library(compiler
  SOURCES quantize.cc layout.cc compile.cc report.cc
  PUBLIC_DEPS sddpg_loihi::formats sddpg_loihi::loihi_model
  PRIVATE_DEPS nlohmann_json::nlohmann_json)
sddpg_add_tool(sddpgc SOURCES sddpgc_main.cc inspect.cc lnet_inspect.cc
               DEPS sddpg_loihi::compiler CLI11::CLI11 nlohmann_json::nlohmann_json)
