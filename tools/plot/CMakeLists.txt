# Line and scatter plots drawn with cairo: PNG through its image surface, SVG through its SVG surface.
add_library(rhpos_plot STATIC plot.cpp)
# PRIVATE: plot.hpp does not include cairo, so its users compile without cairo's include flags.
target_link_libraries(rhpos_plot PRIVATE PkgConfig::CAIRO)
