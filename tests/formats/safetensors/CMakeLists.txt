histpol_add_test(NAME safetensors_test
  SOURCES safetensors_test.cpp corpus_replay_test.cpp fuzz_safetensors.cpp
  LIBS histpol_safetensors TIMEOUT 60)
target_compile_definitions(safetensors_test PRIVATE
  HISTPOL_SAFETENSORS_CORPUS="${CMAKE_CURRENT_SOURCE_DIR}/corpus")

# With clang, also build the libFuzzer binary (run it by hand; see fuzz_safetensors.cpp).
if(CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  add_executable(fuzz_safetensors fuzz_safetensors.cpp)
  target_link_libraries(fuzz_safetensors PRIVATE histpol_safetensors)
  target_compile_options(fuzz_safetensors PRIVATE -fsanitize=fuzzer,address)
  target_link_options(fuzz_safetensors PRIVATE -fsanitize=fuzzer,address)
endif()
