sddpg_add_library(runtime
  SOURCES float_reference.cc ann_executor.cc engine.cc engine_step.cc delivery_planner.cc
          engine_distribution.cc partition.cc thread_team.cc
          kernels/block_add_portable.cc kernels/block_add_avx2.cc kernels/block_add_avx512.cc
          kernels/block_add_select.cc energy_report.cc synthetic_program.cc controller.cc report.cc
          dequantize.cc timing_model.cc program_layers.cc verify.cc
  PUBLIC_DEPS sddpg_loihi::formats sddpg_loihi::loihi_model sddpg_loihi::x86_host
              sddpg_loihi::compiler
  PRIVATE_DEPS Eigen3::Eigen nlohmann_json::nlohmann_json)

sddpg_add_tool(loihi-emu SOURCES loihi_emu_main.cc emu_scale_cli.cc synthetic_cli.cc
               DEPS sddpg_loihi::runtime CLI11::CLI11 nlohmann_json::nlohmann_json)

# MPI is optional at configure time (SDDPG_HAVE_MPI): without it loihi-emu
# runs threads only and refuses an mpirun launch with a clear message.
if(SDDPG_HAVE_MPI)
  # Not installed: the exported package stays free of an MPI dependency.
  add_library(sddpg_runtime_mpi STATIC mpi_context.cc)
  add_library(sddpg_loihi::runtime_mpi ALIAS sddpg_runtime_mpi)
  target_compile_options(sddpg_runtime_mpi PRIVATE ${SDDPG_WARNINGS})
  target_link_libraries(sddpg_runtime_mpi PUBLIC sddpg_loihi::runtime MPI::MPI_CXX)
  target_link_libraries(loihi-emu PRIVATE sddpg_loihi::runtime_mpi)
  target_compile_definitions(loihi-emu PRIVATE SDDPG_HAVE_MPI=1)
endif()

# The engine's internal headers (engine_state.h, kernels/) are private.
target_include_directories(sddpg_runtime PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
