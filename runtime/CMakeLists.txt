sddpg_add_library(runtime
  SOURCES float_reference.cc ann_executor.cc engine.cc engine_step.cc delivery_planner.cc
          kernels/block_add_portable.cc kernels/block_add_avx2.cc kernels/block_add_avx512.cc
          kernels/block_add_select.cc energy_report.cc synthetic_program.cc controller.cc report.cc
          dequantize.cc timing_model.cc program_layers.cc verify.cc
  PUBLIC_DEPS sddpg_loihi::formats sddpg_loihi::loihi_model sddpg_loihi::x86_host
              sddpg_loihi::compiler
  PRIVATE_DEPS Eigen3::Eigen nlohmann_json::nlohmann_json)

sddpg_add_tool(loihi-emu SOURCES loihi_emu_main.cc
               DEPS sddpg_loihi::runtime CLI11::CLI11 nlohmann_json::nlohmann_json)

# The engine's internal headers (engine_state.h, kernels/) are private.
target_include_directories(sddpg_runtime PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
