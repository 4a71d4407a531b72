# The hardware model: chip geometry and limits (chip.h), the bit-level
# compartment arithmetic (arithmetic.h, mostly header-only so the emulator's
# hot loop inlines it), synapse-memory accounting and energy profiles.
sddpg_add_library(loihi_model
  SOURCES arithmetic.cc synapse_memory.cc energy_profile.cc
  PUBLIC_DEPS sddpg_loihi::base)
