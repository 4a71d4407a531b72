# The closed-loop mapless navigation example: a 2-D simulator of the SDDPG
# Gazebo training world, the robot controller that embeds the runtime, and
# the nav-eval evaluation tool.
sddpg_add_library(nav
  SOURCES world.cc lidar.cc observation.cc robot.cc episodes.cc nav_controller.cc evaluation.cc
  PUBLIC_DEPS sddpg_loihi::base sddpg_loihi::formats sddpg_loihi::runtime sddpg_loihi::x86_host
  PRIVATE_DEPS tinyxml2::tinyxml2 nlohmann_json::nlohmann_json)

sddpg_add_tool(nav-eval SOURCES nav_eval_main.cc parallel_episodes.cc
               DEPS sddpg_loihi::nav sddpg_loihi::compiler CLI11::CLI11 nlohmann_json::nlohmann_json)
target_include_directories(nav-eval PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
