# The data every stage hands on: the framework-neutral float network
# (SanModel), the compiled Program (schema lnet.fbs, flatbuffers object API)
# with its validator, and the quantized-layer record. No file I/O here.
set(LNET_SCHEMA ${CMAKE_CURRENT_SOURCE_DIR}/lnet.fbs)
set(LNET_GENERATED_DIR ${CMAKE_CURRENT_BINARY_DIR}/include/sddpg/ir)
set(LNET_GENERATED ${LNET_GENERATED_DIR}/lnet_generated.h)
add_custom_command(
  OUTPUT ${LNET_GENERATED}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${LNET_GENERATED_DIR}
  COMMAND flatbuffers::flatc --cpp --gen-object-api --scoped-enums --cpp-std c++17
          -o ${LNET_GENERATED_DIR} ${LNET_SCHEMA}
  DEPENDS ${LNET_SCHEMA} flatbuffers::flatc
  COMMENT "flatc: generating lnet_generated.h from lnet.fbs")
add_custom_target(sddpg_lnet_schema DEPENDS ${LNET_GENERATED})

sddpg_add_library(ir
  SOURCES san_model.cc program.cc ${LNET_GENERATED}
  PUBLIC_DEPS sddpg_loihi::base sddpg_loihi::loihi_model flatbuffers::flatbuffers)
target_include_directories(sddpg_ir PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}/include>)
add_dependencies(sddpg_ir sddpg_lnet_schema)
install(FILES ${LNET_GENERATED} ${LNET_SCHEMA} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/sddpg/ir)
