sddpg_add_library(compiler
  SOURCES quantize.cc layout.cc compile.cc report.cc load_model.cc lnet_inspect.cc
  PUBLIC_DEPS sddpg_loihi::formats sddpg_loihi::loihi_model
  PRIVATE_DEPS nlohmann_json::nlohmann_json)
# sddpgc verify runs the emulator, so the tool (not the compiler library)
# links the runtime.
sddpg_add_tool(sddpgc SOURCES sddpgc_main.cc inspect.cc verify_cli.cc convert_cli.cc
                       export_nir_cli.cc
               DEPS sddpg_loihi::compiler sddpg_loihi::runtime sddpg_loihi::converter CLI11::CLI11
                    nlohmann_json::nlohmann_json)
