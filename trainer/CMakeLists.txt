# The SDDPG co-learning trainer (issue 8): the SAN actor with extended STBP,
# the DDPG baseline actor, the deep critic and the curriculum on the nav
# simulator (sim/), and the sddpg-train tool.
find_package(OpenMP REQUIRED COMPONENTS CXX)
sddpg_add_library(trainer
  SOURCES networks.cc nav_env.cc trainer_config.cc replay_buffer.cc trainer_snapshot.cc
          trainer_loop.cc
  # OpenMP lets Eigen split its matrix products over cores (--threads).
  PUBLIC_DEPS sddpg_loihi::base sddpg_loihi::ir sddpg_loihi::formats sddpg_loihi::sim sddpg_loihi::x86_host
              Eigen3::Eigen OpenMP::OpenMP_CXX
  PRIVATE_DEPS nlohmann_json::nlohmann_json)

sddpg_add_tool(sddpg-train SOURCES sddpg_train_main.cc
               DEPS sddpg_loihi::trainer sddpg_loihi::formats CLI11::CLI11
                    nlohmann_json::nlohmann_json)
