# safetensors: strict reader and writer of the huggingface safetensors format.
add_library(histpol_safetensors safetensors.cpp json.cpp)
target_include_directories(histpol_safetensors PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(histpol_safetensors PUBLIC histpol_base)
