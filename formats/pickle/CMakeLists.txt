# pickle: a safe reader for the pickled dicts numpy writes with np.save(allow_pickle=True),
# and a writer producing the same structure. Nothing is ever executed.
add_library(histpol_pickle pickle_value.cpp unpickler.cpp pickler.cpp)
target_link_libraries(histpol_pickle PUBLIC histpol_npy histpol_base)
histpol_cli_library(histpol_pickle)
