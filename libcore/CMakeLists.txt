# libcore: everything above the file formats. Data flows one way:
#   base -> formats -> geometry -> sim / perception -> autograd -> nn -> policy -> runtime -> cli
# Each subfolder is one module with its own CMakeLists.txt and library target.

add_subdirectory(base)
histpol_cli_library(histpol_base)
# Modules are added in dependency order; a module folder that does not exist yet is skipped.
foreach(module geometry sim autograd nn optim perception trackeval dataset policy runtime)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()
