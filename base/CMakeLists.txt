sddpg_add_library(base SOURCES status.cc file_util.cc random.cc)
