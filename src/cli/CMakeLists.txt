# The tools' shared command-line plumbing (cli/tool.hpp): --version, exit codes, renamed flags,
# the error-catching main. For tools/ only: not exported or installed (CLI11 stays out of the
# package's interface).
add_library(rasr_cli STATIC tool.cpp)
target_include_directories(rasr_cli PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(rasr_cli PUBLIC rasr::rasr rasr::io CLI11::CLI11 PRIVATE fmt::fmt)
target_compile_options(rasr_cli PRIVATE -Wall -Wextra)
