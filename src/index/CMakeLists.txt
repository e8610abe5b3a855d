# Visual vocabulary (hierarchical k-means training + quantizer) and Hamming embedding.
add_library(cpfloc_index STATIC
  centroid_panels.cc
  deterministic_random.cc
  distance_kernels.cc
  hamming_embedding.cc
  int8_centroids.cc
  int8_kernels.cc
  int16_projection.cc
  kmeans.cc
  quantizer.cc
  vocabulary_training.cc)
target_include_directories(cpfloc_index PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(cpfloc_index PUBLIC cpfloc_util Eigen3::Eigen Threads::Threads)
# Reproducible arithmetic: the random projection and the reference (portable) projections must
# not change with the compiler's multiply-add contraction (e.g. a wider CPFLOC_MARCH).
set_source_files_properties(deterministic_random.cc distance_kernels.cc hamming_embedding.cc
  PROPERTIES COMPILE_OPTIONS "-ffp-contract=off")
