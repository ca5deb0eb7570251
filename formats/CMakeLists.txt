# formats: on-disk formats (NPY, safe pickle, safetensors, the episode store, RISE and RH20T
# sources) and the ingest stage that turns sources into a store. Each subfolder is one module.
foreach(module npy pickle safetensors image store rise rh20t ingest)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()
