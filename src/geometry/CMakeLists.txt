# Camera models, minimal solvers, generic RANSAC, pose refinement. Depends on Eigen and util only.
add_library(cpfloc_geometry STATIC
  camera_model.cc
  solvers/polynomial.cc
  solvers/p3p.cc
  solvers/p4pf.cc
  absolute_pose_estimators.cc
  pose_refinement.cc)
target_include_directories(cpfloc_geometry PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(cpfloc_geometry PUBLIC cpfloc_util Eigen3::Eigen)
# Sanitized builds (CPFLOC_SANITIZE) compile the P4Pf solver uninstrumented, at -O1 and without
# debug information: its Eigen-expanded arithmetic took > 6 CPU-minutes and 4.5 GB under ASan +
# UBSan and still > 204 CPU-s uninstrumented at the build's -O2 -g; -O1 -g0 takes ~110 s
# (docs/RELIABILITY.md, "Sanitizers"). It is safe to leave out: SolveP4Pf reads only its two
# fixed-size arrays of four points and the options, touches no shared state but a function-local
# constant table, and parses no input; its callers (the estimators, the tests) stay instrumented.
if(CPFLOC_SANITIZE)
  set_source_files_properties(solvers/p4pf.cc PROPERTIES COMPILE_OPTIONS "-fno-sanitize=all;-O1;-g0")
endif()
