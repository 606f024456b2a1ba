# The tools' shared command-line plumbing (cli/tool.hpp): --version, exit codes, renamed flags,
# the error-catching main. For tools/ only: not exported or installed (CLI11 stays out of the
# package's interface).
add_library(rasr_cli STATIC tool.cpp)
target_include_directories(rasr_cli PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(rasr_cli PUBLIC rasr::rasr rasr::io CLI11::CLI11 PRIVATE fmt::fmt)
target_compile_options(rasr_cli PRIVATE -Wall -Wextra)
# The commit of the configured tree (re-read when HEAD moves); "unknown" outside git.
execute_process(COMMAND git rev-parse --short=12 HEAD WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
                OUTPUT_VARIABLE rasr_git_commit OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET RESULT_VARIABLE rasr_git_rc)
if(NOT rasr_git_rc EQUAL 0 OR NOT rasr_git_commit)
  set(rasr_git_commit unknown)
endif()
execute_process(COMMAND git rev-parse --git-path HEAD WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
                OUTPUT_VARIABLE rasr_git_head OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(rasr_git_head)
  get_filename_component(rasr_git_head ${rasr_git_head} ABSOLUTE BASE_DIR ${PROJECT_SOURCE_DIR})
  if(EXISTS ${rasr_git_head})
    set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${rasr_git_head})
  endif()
endif()
target_compile_definitions(rasr_cli PRIVATE RASR_VERSION="${PROJECT_VERSION}" RASR_GIT_COMMIT="${rasr_git_commit}")
