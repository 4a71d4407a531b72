# The two command-line tools. Each main only parses the command line and
# dispatches to subcommands whose code sits beside the library it drives
# (compiler/, fidelity/, converter/, formats/); the binaries stay where the
# contract and the scripts expect them: build/compiler/sddpgc and
# build/runtime/loihi-emu.
sddpg_add_tool(sddpgc SOURCES sddpgc_main.cc
               DEPS sddpg_loihi::compiler_cli sddpg_loihi::fidelity_cli sddpg_loihi::converter_cli
                    sddpg_loihi::formats_cli sddpg_loihi::runtime_cli CLI11::CLI11
                    nlohmann_json::nlohmann_json)
set_target_properties(sddpgc PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/compiler)

sddpg_add_tool(loihi-emu SOURCES loihi_emu_main.cc
               DEPS sddpg_loihi::runtime sddpg_loihi::runtime_cli sddpg_loihi::fidelity
                    sddpg_loihi::formats CLI11::CLI11 nlohmann_json::nlohmann_json)
set_target_properties(loihi-emu PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/runtime)
