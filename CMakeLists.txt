cmake_minimum_required(VERSION 3.18)
project(specpoly LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
# Root isolation depends on exact signs: never -ffast-math. -ffp-contract=off keeps results
# identical between machines with and without FMA, which the tests compare across builds.
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  add_compile_options(-Wall -Wextra -fno-fast-math -ffp-contract=off)
endif()

find_package(Threads REQUIRED)

# AddressSanitizer + UndefinedBehaviorSanitizer for the core and the extension (.ci/sanitize).
# Any UB report aborts (-fno-sanitize-recover) instead of printing and going on; -g gives the
# reports file:line. The extension then needs the ASan runtime loaded first: run Python with
# LD_PRELOAD=$(gcc -print-file-name=libasan.so), as .ci/sanitize does.
option(SPECPOLY_SANITIZE "Build with -fsanitize=address,undefined" OFF)
set(SPECPOLY_SANITIZE_FLAGS -fsanitize=address,undefined -fno-omit-frame-pointer
    -fno-sanitize-recover=undefined)
if(SPECPOLY_SANITIZE AND NOT CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  message(FATAL_ERROR "SPECPOLY_SANITIZE needs GCC or Clang")
endif()
function(specpoly_sanitize target)
  if(SPECPOLY_SANITIZE)
    target_compile_options(${target} PRIVATE ${SPECPOLY_SANITIZE_FLAGS} -g)
    target_link_options(${target} PRIVATE ${SPECPOLY_SANITIZE_FLAGS})
  endif()
endfunction()

# The C++ core: no Python includes.
add_library(specpoly_core STATIC
  src/specpoly/solver/single.cpp
  src/specpoly/solver/chain.cpp
  src/specpoly/solver/pair.cpp
  src/specpoly/solver/batch.cpp
  src/specpoly/solver/config.cpp
  src/specpoly/render/beams.cpp
  src/specpoly/render/glints.cpp
  src/specpoly/render/hierarchy.cpp
  src/specpoly/render/caustics_integrator.cpp
  src/specpoly/render/chain_gather.cpp
  src/specpoly/render/closed_bodies.cpp
  src/specpoly/render/chain_spec.cpp
  src/specpoly/render/light_sampling.cpp
  src/specpoly/render/manifold_walk.cpp
  src/specpoly/render/microfacet.cpp
  src/specpoly/render/render_config.cpp
  src/specpoly/render/render_context.cpp
  src/specpoly/render/renderer.cpp
  src/specpoly/render/sampled_caustics.cpp
  src/specpoly/render/splat.cpp)
target_include_directories(specpoly_core PUBLIC src)
target_link_libraries(specpoly_core PUBLIC Threads::Threads)
specpoly_sanitize(specpoly_core)

if(SKBUILD)
  find_package(Python 3.9 COMPONENTS Interpreter Development.Module REQUIRED)
  find_package(nanobind CONFIG REQUIRED)
  # unstripped when sanitized, so that the reports name functions
  if(SPECPOLY_SANITIZE)
    set(SPECPOLY_NB_STRIP NOSTRIP)
  endif()
  nanobind_add_module(_core NB_STATIC ${SPECPOLY_NB_STRIP}
    src/bindings/module.cpp
    src/bindings/polynomial.cpp
    src/bindings/solver.cpp
    src/bindings/render.cpp
    src/bindings/reference.cpp)
  target_link_libraries(_core PRIVATE specpoly_core)
  specpoly_sanitize(_core)
  install(TARGETS _core LIBRARY DESTINATION specpoly)
endif()
