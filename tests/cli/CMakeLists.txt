histpol_add_test(NAME cli_test SOURCES cli_test.cpp LIBS histpol_base)
add_dependencies(cli_test histpol)
