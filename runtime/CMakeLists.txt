sddpg_add_library(runtime
  SOURCES float_reference.cc ann_executor.cc engine.cc energy_report.cc synthetic_program.cc controller.cc report.cc event_runner.cc
          dequantize.cc timing_model.cc program_layers.cc verify.cc
  PUBLIC_DEPS sddpg_loihi::formats sddpg_loihi::loihi_model sddpg_loihi::x86_host
              sddpg_loihi::compiler
  PRIVATE_DEPS Eigen3::Eigen nlohmann_json::nlohmann_json)

sddpg_add_tool(loihi-emu SOURCES loihi_emu_main.cc
               DEPS sddpg_loihi::runtime CLI11::CLI11 nlohmann_json::nlohmann_json)
