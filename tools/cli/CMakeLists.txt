# rhpos_cli: the command-line idiom of rhpos and rhposd (one option table per command, from which
# parsing and --help come; progress lines; "wrote" lines).
add_library(rhpos_cli STATIC options.cpp progress.cpp)
