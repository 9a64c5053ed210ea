# cmx_render: paper-style figures of a run, off-screen OpenGL through OSMesa (no display).
find_package(PkgConfig REQUIRED)
pkg_check_modules(OSMESA REQUIRED IMPORTED_TARGET osmesa)

add_library(cmx_render STATIC
  renderer.cpp
  figures.cpp
  panels.cpp
  run_data.cpp
  views.cpp
)
target_include_directories(cmx_render PUBLIC ${CMAKE_SOURCE_DIR}/src)
target_link_libraries(cmx_render PUBLIC cmx_core PRIVATE PkgConfig::OSMESA OpenMP::OpenMP_CXX opencv_imgproc)
cmx_warnings(cmx_render)
