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
