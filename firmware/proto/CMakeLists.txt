# Codecs generated from tools/dbc/hil.dbc (tools/gen_codecs.sh); raw integers only.
add_library(hil_proto STATIC hil_dbc.c)
target_include_directories(hil_proto PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
# Generated code: keep -Werror but not -Wconversion (cantools' shifts trip it).
target_compile_options(hil_proto PRIVATE -Wall -Wextra -Werror)
