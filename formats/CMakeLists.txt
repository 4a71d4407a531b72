# The compiled-program schema: flatc generates the C++ reader/builder and the
# object API (ProgramT), which is the in-memory Program every stage shares.
set(LNET_SCHEMA ${CMAKE_CURRENT_SOURCE_DIR}/lnet.fbs)
set(LNET_GENERATED_DIR ${CMAKE_CURRENT_BINARY_DIR}/include/sddpg/formats)
set(LNET_GENERATED ${LNET_GENERATED_DIR}/lnet_generated.h)
add_custom_command(
  OUTPUT ${LNET_GENERATED}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${LNET_GENERATED_DIR}
  COMMAND flatbuffers::flatc --cpp --gen-object-api --scoped-enums --cpp-std c++17
          -o ${LNET_GENERATED_DIR} ${LNET_SCHEMA}
  DEPENDS ${LNET_SCHEMA} flatbuffers::flatc
  COMMENT "flatc: generating lnet_generated.h from lnet.fbs")
add_custom_target(sddpg_lnet_schema DEPENDS ${LNET_GENERATED})

sddpg_add_library(formats
  SOURCES events.cc ndarray.cc pickle.cc pickle_writer.cc san_model.cc sddpg_checkpoint.cc torch_pt.cc lnet.cc traces.cc
          checkpoint.cc nir_hdf5.cc nir_graph.cc nir_import.cc nir_linear.cc nir_export.cc nir_isolated.cc ${LNET_GENERATED}
  PUBLIC_DEPS sddpg_loihi::base sddpg_loihi::loihi_model flatbuffers::flatbuffers
  PRIVATE_DEPS PkgConfig::LIBZIP hdf5::hdf5)
target_include_directories(sddpg_formats PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}/include>)
add_dependencies(sddpg_formats sddpg_lnet_schema)
install(FILES ${LNET_GENERATED} ${LNET_SCHEMA} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/sddpg/formats)
