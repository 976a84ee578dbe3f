# The lowest layer, below kernels/: the project's one error type (error.h), text for
# messages (text.h) and checksums (checksum.h). Its include directory is the repository
# root, so every include is spelled from there: "base/error.h", "kernels/lbs.h".
add_library(kdsm_base STATIC error.cpp text.cpp checksum.cpp)
target_include_directories(kdsm_base PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(kdsm_base PUBLIC ZLIB::ZLIB)
