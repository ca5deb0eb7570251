# npy: NumPy .npy arrays (all numeric dtypes, both byte orders, C and Fortran order), read from
# memory or memory-mapped, and written atomically.
add_library(histpol_npy npy.cpp npy_mmap.cpp)
target_link_libraries(histpol_npy PUBLIC histpol_base)
histpol_cli_library(histpol_npy)
