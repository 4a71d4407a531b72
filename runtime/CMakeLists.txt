# The emulator: runs a Program bit-exactly, the cycle-level timing model,
# energy counters and reports (text, JSON, the HTML page), and the embedding
# API (Controller). It links no file reader but the lnet one
# (Controller::FromFile): a robot controller embedding it needs no HDF5,
# libzip or pickle code.
# The HTML report's page template: edited as files in html/, embedded as
# string constants at build time.
set(html_assets)
foreach(asset IN ITEMS report.css:kReportCss report_body.html:kReportBody report.js:kReportJs)
  string(REPLACE ":" ";" parts ${asset})
  list(GET parts 0 file)
  list(GET parts 1 symbol)
  set(generated ${CMAKE_CURRENT_BINARY_DIR}/html_assets/${file}.cc)
  add_custom_command(
    OUTPUT ${generated}
    COMMAND ${CMAKE_COMMAND} -DINPUT=${CMAKE_CURRENT_SOURCE_DIR}/html/${file} -DOUTPUT=${generated}
            -DNAME=${symbol} -DNAMESPACE=sddpg::runtime::html_assets
            -P ${PROJECT_SOURCE_DIR}/cmake/embed_text.cmake
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/html/${file} ${PROJECT_SOURCE_DIR}/cmake/embed_text.cmake
    COMMENT "Embedding runtime/html/${file}")
  list(APPEND html_assets ${generated})
endforeach()

sddpg_add_library(runtime
  SOURCES engine.cc energy_report.cc synthetic_program.cc distributed_words.cc controller.cc
          report.cc timing_model.cc run_trace.cc html_report.cc event_runner.cc event_lanes.cc
          event_report.cc batch_controller.cc trace_run.cc ${html_assets}
  PUBLIC_DEPS sddpg_loihi::ir sddpg_loihi::loihi_model sddpg_loihi::x86_host
  PRIVATE_DEPS sddpg_loihi::lnet_io nlohmann_json::nlohmann_json)
target_include_directories(sddpg_runtime PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/html)
# The engine beyond its API (engine.cc): the planner, the step, threads and
# ranks, the delivery kernels (Highway, compiled for every SIMD target and
# dispatched at run time: kernels/simd_targets.h); their headers
# (engine_state.h, kernels/) are private.
target_sources(sddpg_runtime PRIVATE engine_step.cc delivery_planner.cc engine_distribution.cc
                                     partition.cc thread_team.cc batch_engine.cc
                                     kernels/delivery_hwy.cc)
target_include_directories(sddpg_runtime PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
# The kernels are Highway code (libhwy: SupportedTargets for the dispatch).
target_link_libraries(sddpg_runtime PRIVATE hwy::hwy)

# `loihi-emu run`'s threads/ranks setup and `loihi-emu synthetic`. Not
# installed (it may link MPI): the exported package stays free of an MPI
# dependency. Not in the runtime-only build (it needs CLI11, and loihi-emu
# is not built there).
if(SDDPG_RUNTIME_ONLY)
  return()
endif()
add_library(sddpg_runtime_cli STATIC emu_scale_cli.cc synthetic_cli.cc)
add_library(sddpg_loihi::runtime_cli ALIAS sddpg_runtime_cli)
target_compile_options(sddpg_runtime_cli PRIVATE ${SDDPG_WARNINGS})
target_link_libraries(sddpg_runtime_cli PUBLIC sddpg_loihi::runtime sddpg_loihi::lnet_io
                                               CLI11::CLI11)

# MPI is optional at configure time (SDDPG_HAVE_MPI): without it loihi-emu
# runs threads only and refuses an mpirun launch with a clear message.
if(SDDPG_HAVE_MPI)
  add_library(sddpg_runtime_mpi STATIC mpi_context.cc)
  add_library(sddpg_loihi::runtime_mpi ALIAS sddpg_runtime_mpi)
  target_compile_options(sddpg_runtime_mpi PRIVATE ${SDDPG_WARNINGS})
  target_link_libraries(sddpg_runtime_mpi PUBLIC sddpg_loihi::runtime MPI::MPI_CXX)
  target_link_libraries(sddpg_runtime_cli PRIVATE sddpg_loihi::runtime_mpi)
  target_compile_definitions(sddpg_runtime_cli PRIVATE SDDPG_HAVE_MPI=1)
endif()
