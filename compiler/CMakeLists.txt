# sddpgc: the compiler library arrives with issue 3; the CLI lives here already
# because `sddpgc inspect` reads checkpoints and programs.
sddpg_add_tool(sddpgc SOURCES sddpgc_main.cc inspect.cc lnet_inspect.cc
               DEPS sddpg_loihi::formats CLI11::CLI11 nlohmann_json::nlohmann_json)
