# The hybrid control runtime (issue 5) built around one folder emitted by `multiarm generate`.
#
#   cmake -S runtime_c -B build [-DMULTIARM_GENERATED_DIR=generated/<system>]
#         [-D<PREFIX>_SINGLE_PRECISION=ON] [-DMULTIARM_SANITIZE=ON] [-DMULTIARM_PYTHON=.venv/bin/python]
#   cmake --build build -j && ctest --test-dir build --output-on-failure
#
# The model prefix, header and precision macro are read from the folder's manifest.json; the
# generated static library <prefix>_model (alias <prefix>::model) comes from add_subdirectory of
# the folder (skipped when the parent project added that folder already), the runtime is the
# static library <prefix>_runtime (alias <prefix>::runtime) with MULTIARM_PREFIX,
# MULTIARM_PREFIX_UPPER and MULTIARM_MODEL_HEADER defined (PUBLIC, so users of the library see
# them too). Every target name carries the model's prefix, so this project, generated folders of
# other prefixes (`multiarm generate --runtime` included) and the parent's targets do not clash.
#
# As the top-level project it also builds the examples and the ctest suite (test_law's
# reference vectors come from the Python model), defaults CMAKE_BUILD_TYPE to Release and
# compiles every target, the generated code included, with -std=c99 -Wall -Wextra -Wpedantic
# -Werror -Wdouble-promotion. As a subproject (add_subdirectory(runtime_c)) it defines only the
# two libraries: no tests, no Python, no build type or warning flags imposed on the parent.
cmake_minimum_required(VERSION 3.21) # PROJECT_IS_TOP_LEVEL
project(multiarm_runtime LANGUAGES C)

set(MULTIARM_GENERATED_DIR "${CMAKE_CURRENT_SOURCE_DIR}/../generated/dual_puma560_rod"
    CACHE PATH "folder emitted by `multiarm generate` (with manifest.json and CMakeLists.txt)")
get_filename_component(MULTIARM_GENERATED_DIR "${MULTIARM_GENERATED_DIR}" ABSOLUTE
                       BASE_DIR "${CMAKE_CURRENT_SOURCE_DIR}")
if(NOT EXISTS "${MULTIARM_GENERATED_DIR}/manifest.json")
  message(FATAL_ERROR "no manifest.json in MULTIARM_GENERATED_DIR=${MULTIARM_GENERATED_DIR}")
endif()
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS
             "${MULTIARM_GENERATED_DIR}/manifest.json")
file(READ "${MULTIARM_GENERATED_DIR}/manifest.json" MULTIARM_MANIFEST)
string(JSON MULTIARM_PREFIX GET "${MULTIARM_MANIFEST}" prefix)
string(JSON MULTIARM_MODEL_HEADER GET "${MULTIARM_MANIFEST}" files header)
string(JSON MULTIARM_PRECISION_MACRO GET "${MULTIARM_MANIFEST}" precision_macro)
string(JSON MULTIARM_DEFAULT_PRECISION GET "${MULTIARM_MANIFEST}" precision)
string(TOUPPER "${MULTIARM_PREFIX}" MULTIARM_PREFIX_UPPER)

if(MULTIARM_DEFAULT_PRECISION STREQUAL "float")
  set(_single_default ON)
else()
  set(_single_default OFF)
endif()
# The generated CMakeLists.txt declares the same option; declaring it first sets the default
# from the manifest. ON = float everywhere (library, runtime, tests).
option(${MULTIARM_PRECISION_MACRO} "Build ${MULTIARM_PREFIX} and the runtime in float"
       ${_single_default})
set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
if(PROJECT_IS_TOP_LEVEL)
  option(MULTIARM_SANITIZE "Build everything with AddressSanitizer + UndefinedBehaviorSanitizer"
         OFF)
  option(MULTIARM_BUILD_TESTS "Build the ctest unit tests and the fuzz driver" ON)
  option(MULTIARM_BUILD_EXAMPLES "Build the examples (rt_loop)" ON)
  option(MULTIARM_REQUIRE_VECTORS
         "Fail when the Python model is unavailable for the law's reference vectors" OFF)
  set(MULTIARM_FUZZ_STEPS 100000 CACHE STRING "steps of the fuzz_step ctest")
  if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
    set(CMAKE_BUILD_TYPE Release CACHE STRING "build type" FORCE)
  endif()
  if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
    add_compile_options(-Wall -Wextra -Wpedantic -Werror -Wdouble-promotion)
    if(MULTIARM_SANITIZE)
      add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all
                          -fno-omit-frame-pointer -g)
      add_link_options(-fsanitize=address,undefined)
    endif()
  endif()
endif()

message(STATUS "multiarm runtime: model ${MULTIARM_PREFIX} from ${MULTIARM_GENERATED_DIR}, "
               "${MULTIARM_PRECISION_MACRO}=${${MULTIARM_PRECISION_MACRO}}, "
               "top level=${PROJECT_IS_TOP_LEVEL}, sanitize=${MULTIARM_SANITIZE}")

# The runtime first: a `multiarm generate --runtime` folder added below then uses this target
# instead of its own copy. If the parent project defined the runtime of this model already (from
# such a folder), that one is used.
if(TARGET ${MULTIARM_PREFIX}_runtime)
  message(STATUS "multiarm runtime: using the target ${MULTIARM_PREFIX}_runtime defined before")
else()
  # every src/*.c (the list generator.resources.runtime_sources gives Python); src/ holds the
  # runtime's private header beside them
  file(GLOB _runtime_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/src/*.c")
  add_library(${MULTIARM_PREFIX}_runtime STATIC ${_runtime_sources})
  add_library(${MULTIARM_PREFIX}::runtime ALIAS ${MULTIARM_PREFIX}_runtime)
  target_include_directories(${MULTIARM_PREFIX}_runtime PUBLIC
                             "${CMAKE_CURRENT_SOURCE_DIR}/include")
  target_compile_definitions(${MULTIARM_PREFIX}_runtime PUBLIC
    MULTIARM_PREFIX=${MULTIARM_PREFIX}
    MULTIARM_PREFIX_UPPER=${MULTIARM_PREFIX_UPPER}
    MULTIARM_MODEL_HEADER="${MULTIARM_MODEL_HEADER}")
  target_link_libraries(${MULTIARM_PREFIX}_runtime PUBLIC ${MULTIARM_PREFIX}_model)
endif()

# The model: the generated folder's own CMakeLists.txt, unless the parent project added it (it
# then refuses a second, different folder with the same prefix itself).
if(NOT TARGET ${MULTIARM_PREFIX}_model)
  add_subdirectory("${MULTIARM_GENERATED_DIR}" "${CMAKE_CURRENT_BINARY_DIR}/generated")
endif()
if(NOT TARGET ${MULTIARM_PREFIX}_model)
  message(FATAL_ERROR "multiarm runtime: ${MULTIARM_GENERATED_DIR} defines no target "
                      "${MULTIARM_PREFIX}_model (generated by an older multiarm): regenerate it")
endif()
get_target_property(_model_dir ${MULTIARM_PREFIX}_model SOURCE_DIR)
file(REAL_PATH "${_model_dir}" _model_dir)
file(REAL_PATH "${MULTIARM_GENERATED_DIR}" _wanted_dir)
if(NOT _model_dir STREQUAL _wanted_dir)
  message(FATAL_ERROR "multiarm runtime: the model target ${MULTIARM_PREFIX}_model comes from "
                      "${_model_dir}, not MULTIARM_GENERATED_DIR=${MULTIARM_GENERATED_DIR}")
endif()

if(NOT PROJECT_IS_TOP_LEVEL)
  return()
endif()

if(MULTIARM_BUILD_EXAMPLES)
  add_executable(embedded_step examples/embedded_step.c)
  target_link_libraries(embedded_step PRIVATE ${MULTIARM_PREFIX}::runtime)
  if(UNIX)
    add_executable(rt_loop examples/rt_loop.c)
    target_link_libraries(rt_loop PRIVATE ${MULTIARM_PREFIX}::runtime)
  endif()
endif()

if(MULTIARM_BUILD_TESTS)
  enable_testing()
  foreach(t test_params test_safety test_sensor test_payload test_observer test_numerics
            test_nullspace test_friction test_jts test_pose_integral test_feedforward
            test_velocity_lag test_work)
    add_executable(${t} tests/${t}.c)
    target_link_libraries(${t} PRIVATE ${MULTIARM_PREFIX}::runtime)
    add_test(NAME ${t} COMMAND ${t})
  endforeach()

  add_executable(fuzz_step tests/fuzz_step.c)
  target_link_libraries(fuzz_step PRIVATE ${MULTIARM_PREFIX}::runtime)
  add_test(NAME fuzz_step COMMAND fuzz_step ${MULTIARM_FUZZ_STEPS} 1)

  if(TARGET rt_loop)
    add_test(NAME rt_loop_smoke COMMAND rt_loop 20)
  endif()
  if(TARGET embedded_step)
    add_test(NAME embedded_step COMMAND embedded_step)
  endif()

  # libFuzzer target, when the compiler is clang (optional; not a ctest).
  if(CMAKE_C_COMPILER_ID MATCHES "Clang")
    add_executable(fuzz_libfuzzer tests/fuzz_libfuzzer.c)
    target_compile_options(fuzz_libfuzzer PRIVATE -fsanitize=fuzzer)
    target_link_options(fuzz_libfuzzer PRIVATE -fsanitize=fuzzer)
    target_link_libraries(fuzz_libfuzzer PRIVATE ${MULTIARM_PREFIX}::runtime)
  endif()

  # Reference values of each term of the law, computed through the Python model
  # (tests/make_vectors.py) into a header that test_law includes.
  set(_default_python "")
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/../.venv/bin/python")
    set(_default_python "${CMAKE_CURRENT_SOURCE_DIR}/../.venv/bin/python")
  else()
    find_program(_found_python NAMES python3 python)
    if(_found_python)
      set(_default_python "${_found_python}")
    endif()
  endif()
  set(MULTIARM_PYTHON "${_default_python}" CACHE FILEPATH
      "Python with the generator package (for tests/make_vectors.py)")
  set(_have_model OFF)
  if(MULTIARM_PYTHON)
    execute_process(COMMAND "${MULTIARM_PYTHON}" -c "import generator.model.symbolic_system"
                    WORKING_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}/.."
                    RESULT_VARIABLE _rc OUTPUT_QUIET ERROR_QUIET)
    if(_rc EQUAL 0)
      set(_have_model ON)
    endif()
  endif()
  if(_have_model)
    set(_vectors "${CMAKE_CURRENT_BINARY_DIR}/vectors/${MULTIARM_PREFIX}_vectors.h")
    add_custom_command(
      OUTPUT "${_vectors}"
      COMMAND "${MULTIARM_PYTHON}" "${CMAKE_CURRENT_SOURCE_DIR}/tests/make_vectors.py"
              --generated "${MULTIARM_GENERATED_DIR}" --out "${_vectors}"
      DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/tests/make_vectors.py"
              "${MULTIARM_GENERATED_DIR}/manifest.json"
      WORKING_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}/.."
      COMMENT "reference vectors of the control law from the Python model")
    add_executable(test_law tests/test_law.c "${_vectors}")
    target_include_directories(test_law PRIVATE "${CMAKE_CURRENT_BINARY_DIR}/vectors")
    target_compile_definitions(test_law PRIVATE
      MULTIARM_VECTORS_HEADER="${MULTIARM_PREFIX}_vectors.h")
    target_link_libraries(test_law PRIVATE ${MULTIARM_PREFIX}::runtime)
    add_test(NAME test_law COMMAND test_law)
  elseif(MULTIARM_REQUIRE_VECTORS)
    message(FATAL_ERROR "MULTIARM_PYTHON='${MULTIARM_PYTHON}' cannot import the generator "
                        "package: test_law's reference vectors need it")
  else()
    message(WARNING "no Python with the generator package (MULTIARM_PYTHON): test_law skipped")
  endif()
endif()
