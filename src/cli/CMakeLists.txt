# The tools' shared command-line plumbing (cli/tool.hpp): --version, exit codes, renamed flags,
# the error-catching main. For tools/ only: not exported or installed (CLI11 stays out of the
# package's interface).
set(rasr_git_header ${CMAKE_CURRENT_BINARY_DIR}/generated/rasr_git_commit.h)
add_custom_target(rasr_git_commit
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DOUT=${rasr_git_header}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/git_commit.cmake
  BYPRODUCTS ${rasr_git_header}
  COMMENT "rasr --version: git commit")
add_library(rasr_cli STATIC tool.cpp)
add_dependencies(rasr_cli rasr_git_commit)
target_include_directories(rasr_cli PUBLIC ${PROJECT_SOURCE_DIR}/src PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(rasr_cli PUBLIC rasr::rasr rasr::io CLI11::CLI11 PRIVATE fmt::fmt)
target_compile_options(rasr_cli PRIVATE -Wall -Wextra)
target_compile_definitions(rasr_cli PRIVATE RASR_VERSION="${PROJECT_VERSION}")
