# cli: the `histpol` executable. It only maps flags onto each stage's Options and prints Summaries.
# Every cmd_*.cpp registers one subcommand; libraries that the CLI needs add themselves to the
# global property HISTPOL_CLI_LIBS (see histpol_cli_library in libcore/CMakeLists.txt).
file(GLOB HISTPOL_CMD_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cmd_*.cpp)
add_executable(histpol main.cpp cli_common.cpp ${HISTPOL_CMD_SOURCES})
get_property(HISTPOL_CLI_LIBS GLOBAL PROPERTY HISTPOL_CLI_LIBS)
target_link_libraries(histpol PRIVATE ${HISTPOL_CLI_LIBS} CLI11::CLI11 nlohmann_json::nlohmann_json)
set_target_properties(histpol PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
