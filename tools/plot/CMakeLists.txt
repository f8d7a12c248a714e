# PNG line and scatter plots with no outside dependency (own rasteriser and PNG encoder).
add_library(rhpos_plot STATIC plot.cpp png.cpp)
