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
  SOURCES float_reference.cc ann_executor.cc engine.cc energy_report.cc synthetic_program.cc controller.cc report.cc
          dequantize.cc timing_model.cc program_layers.cc verify.cc run_trace.cc html_report.cc
          ${html_assets}
  PUBLIC_DEPS sddpg_loihi::formats sddpg_loihi::loihi_model sddpg_loihi::x86_host
              sddpg_loihi::compiler
  PRIVATE_DEPS Eigen3::Eigen nlohmann_json::nlohmann_json)
target_include_directories(sddpg_runtime PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/html)

sddpg_add_tool(loihi-emu SOURCES loihi_emu_main.cc
               DEPS sddpg_loihi::runtime CLI11::CLI11 nlohmann_json::nlohmann_json)
