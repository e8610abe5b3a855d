// views.h views over an in-memory ModelContent, so code and tests that work on views can run
// without writing a model file. The views point into the content (which must outlive them) and
// into one owned array (|P^d| per image, which ModelContent keeps inside ModelImageInfo).
#pragma once

#include <cstdint>
#include <vector>

#include "model/model_content.h"
#include "model/views.h"

namespace cpfloc {

// The five typed views a loaded model exposes, as one value.
struct ModelViews {
  VocabularyView vocabulary;
  HammingEmbeddingView hamming_embedding;
  InvertedFileView inverted_file;
  VisibilityView visibility;
  PointsView points;
};

// Move-only: visibility.image_num_points points into the owned vector, whose buffer a move
// keeps and a copy would not.
class ContentViews {
 public:
  explicit ContentViews(const ModelContent& content);
  ContentViews(ContentViews&&) = default;
  ContentViews& operator=(ContentViews&&) = default;
  ContentViews(const ContentViews&) = delete;
  ContentViews& operator=(const ContentViews&) = delete;

  // Same accessor names as Model, so templated code and tests can take either.
  const VocabularyView& vocabulary() const { return views_.vocabulary; }
  const HammingEmbeddingView& hamming_embedding() const { return views_.hamming_embedding; }
  const InvertedFileView& inverted_file() const { return views_.inverted_file; }
  const VisibilityView& visibility() const { return views_.visibility; }
  const PointsView& points() const { return views_.points; }
  const ModelViews& views() const { return views_; }

 private:
  std::vector<uint32_t> image_num_points_;
  ModelViews views_;
};

// No validation: the content should pass ValidateModelContent (model/validation.h) first, as
// the request path indexes the views without checks. Point image ids are exposed as uint32.
ContentViews MakeViews(const ModelContent& content);

}  // namespace cpfloc
