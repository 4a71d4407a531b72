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
  SOURCES engine.cc energy_report.cc synthetic_program.cc controller.cc report.cc timing_model.cc
          run_trace.cc html_report.cc event_runner.cc ${html_assets}
  PUBLIC_DEPS sddpg_loihi::ir sddpg_loihi::loihi_model sddpg_loihi::x86_host
  PRIVATE_DEPS sddpg_loihi::lnet_io nlohmann_json::nlohmann_json)
target_include_directories(sddpg_runtime PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/html)
