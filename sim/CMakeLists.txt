# The 2-D robot world of the SDDPG training environments: the world (SDF
# reader), lidar, differential-drive kinematics, episodes and the closed loop
# behind a Driver interface. Depends on base only.
sddpg_add_library(sim
  SOURCES world.cc lidar.cc observation.cc robot.cc episodes.cc simulator.cc
  PUBLIC_DEPS sddpg_loihi::base
  PRIVATE_DEPS tinyxml2::tinyxml2)
