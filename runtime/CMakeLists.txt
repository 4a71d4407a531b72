# The emulator: runs a Program bit-exactly, the cycle-level timing model,
# energy counters and reports, and the embedding API (Controller). It links
# no file reader but the lnet one (Controller::FromFile): a robot controller
# embedding it needs no HDF5, libzip or pickle code.
sddpg_add_library(runtime
  SOURCES engine.cc energy_report.cc synthetic_program.cc controller.cc report.cc timing_model.cc
  PUBLIC_DEPS sddpg_loihi::ir sddpg_loihi::loihi_model sddpg_loihi::x86_host
  PRIVATE_DEPS sddpg_loihi::lnet_io nlohmann_json::nlohmann_json)
