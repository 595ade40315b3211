# Static library of the multi-arm model of system "dual_puma560_rod" (multiarm 0.3.0).
# Use:  add_subdirectory(dual_puma560_rod)  then  target_link_libraries(app PRIVATE dual_puma560_rod::model)
# Targets: dual_puma560_rod::model (ALIAS of dual_puma560_rod_model).
# Adding this folder again (or after runtime_c/ added it) is harmless; another model with the
# prefix dual_puma560_rod in the same project is an error.
# Precision: -DDUAL_PUMA560_ROD_SINGLE_PRECISION=ON|OFF (default OFF, from --precision double).
cmake_minimum_required(VERSION 3.13)
if(TARGET dual_puma560_rod_model)
  get_target_property(_dual_puma560_rod_there dual_puma560_rod_model SOURCE_DIR)
  get_filename_component(_dual_puma560_rod_there "${_dual_puma560_rod_there}" REALPATH)
  get_filename_component(_dual_puma560_rod_here "${CMAKE_CURRENT_SOURCE_DIR}" REALPATH)
  if(NOT _dual_puma560_rod_there STREQUAL _dual_puma560_rod_here)
    message(FATAL_ERROR "dual_puma560_rod: ${_dual_puma560_rod_there} defines a model with this prefix already; "
                        "generate one of the two with another --prefix")
  endif()
  return()
endif()
project(dual_puma560_rod LANGUAGES C)
# Built on its own with no build type, the model would compile unoptimised (several times
# slower); as a subproject it takes the parent's choice, never this one.
if(CMAKE_SOURCE_DIR STREQUAL CMAKE_CURRENT_SOURCE_DIR AND NOT CMAKE_BUILD_TYPE
   AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type (multiarm default: Release)" FORCE)
endif()

option(DUAL_PUMA560_ROD_SINGLE_PRECISION "Build dual_puma560_rod in single precision (float)" OFF)

add_library(dual_puma560_rod_model STATIC dual_puma560_rod.c)
add_library(dual_puma560_rod::model ALIAS dual_puma560_rod_model)
target_include_directories(dual_puma560_rod_model PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
set_target_properties(dual_puma560_rod_model PROPERTIES OUTPUT_NAME dual_puma560_rod C_STANDARD 99
                      C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
if(DUAL_PUMA560_ROD_SINGLE_PRECISION)
  target_compile_definitions(dual_puma560_rod_model PUBLIC DUAL_PUMA560_ROD_SINGLE_PRECISION=1)
else()
  target_compile_definitions(dual_puma560_rod_model PUBLIC DUAL_PUMA560_ROD_SINGLE_PRECISION=0)
endif()
if(NOT MSVC)
  target_link_libraries(dual_puma560_rod_model PUBLIC m)
endif()

# Every source compiled here is the file multiarm generated (its SHA-256 as in manifest.json):
# an edited file stops the configure, and editing one re-runs it. Regenerate instead.
foreach(_dual_puma560_rod_entry
  dual_puma560_rod.c=9b7d35fdb08f50aeb1c8c5420c7491ebb1085a29dfdcd0e9d72589b9a9ed7cf1
  dual_puma560_rod.h=c832ddfda0a1d16c39cbe0f7bb884adc98a5c48249deb19380bc7fd134fc0926)
  string(REPLACE "=" ";" _dual_puma560_rod_pair "${_dual_puma560_rod_entry}")
  list(GET _dual_puma560_rod_pair 0 _dual_puma560_rod_file)
  list(GET _dual_puma560_rod_pair 1 _dual_puma560_rod_want)
  set(_dual_puma560_rod_path "${CMAKE_CURRENT_SOURCE_DIR}/${_dual_puma560_rod_file}")
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${_dual_puma560_rod_path}")
  if(NOT EXISTS "${_dual_puma560_rod_path}")
    message(FATAL_ERROR "dual_puma560_rod: ${_dual_puma560_rod_file} is missing; "
                        "regenerate the folder (multiarm generate)")
  endif()
  file(SHA256 "${_dual_puma560_rod_path}" _dual_puma560_rod_got)
  if(NOT _dual_puma560_rod_got STREQUAL _dual_puma560_rod_want)
    message(FATAL_ERROR "dual_puma560_rod: ${_dual_puma560_rod_file} is not the file multiarm "
                        "generated (SHA-256 ${_dual_puma560_rod_got}, manifest "
                        "${_dual_puma560_rod_want}); regenerate the folder instead of editing it")
  endif()
endforeach()
