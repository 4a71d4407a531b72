# The closed-loop mapless navigation example: the robot controller that
# embeds the runtime (or the float SAN, or the DDPG actor) as a sim::Driver,
# the evaluation outputs, and the nav-eval tool.
sddpg_add_library(nav
  SOURCES nav_controller.cc evaluation.cc
  PUBLIC_DEPS sddpg_loihi::base sddpg_loihi::sim sddpg_loihi::ir sddpg_loihi::runtime
              sddpg_loihi::fidelity sddpg_loihi::x86_host
  PRIVATE_DEPS nlohmann_json::nlohmann_json)

sddpg_add_tool(nav-eval SOURCES nav_eval_main.cc parallel_episodes.cc
               DEPS sddpg_loihi::nav sddpg_loihi::compiler sddpg_loihi::formats
                    sddpg_loihi::runtime_cli CLI11::CLI11 nlohmann_json::nlohmann_json)
target_include_directories(nav-eval PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
