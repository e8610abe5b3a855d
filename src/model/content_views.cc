#include "model/content_views.h"

namespace cpfloc {

ContentViews::ContentViews(const ModelContent& content) {
  image_num_points_.reserve(content.images.size());
  for (const ModelImageInfo& image : content.images) {
    image_num_points_.push_back(image.num_points_seen);
  }

  VocabularyView& vocabulary = views_.vocabulary;
  vocabulary.num_coarse = content.num_coarse();
  vocabulary.num_words = content.num_words;
  vocabulary.coarse_centroids = content.coarse_centroids;
  vocabulary.coarse_word_offsets = content.coarse_word_offsets;
  vocabulary.word_centroids = content.word_centroids;

  const uint32_t words_per_signature = content.signature_bits / 64;
  HammingEmbeddingView& hamming = views_.hamming_embedding;
  hamming.signature_bits = content.signature_bits;
  hamming.words_per_signature = words_per_signature;
  hamming.projection = content.projection;
  hamming.thresholds = content.thresholds;

  InvertedFileView& inverted = views_.inverted_file;
  inverted.num_words = content.num_words;
  inverted.words_per_signature = words_per_signature;
  inverted.word_entry_offsets = content.word_entry_offsets;
  inverted.entry_point_ids = content.entry_point_ids;
  inverted.entry_signatures = content.entry_signatures;

  VisibilityView& visibility = views_.visibility;
  visibility.num_points = content.num_points();
  visibility.num_images = static_cast<uint32_t>(content.images.size());
  visibility.point_image_offsets = content.point_image_offsets;
  visibility.point_image_ids32 = content.point_image_ids;
  visibility.image_num_points = image_num_points_;

  PointsView& points = views_.points;
  points.num_points = content.num_points();
  for (int i = 0; i < 3; ++i) points.origin[i] = content.origin[i];
  points.offsets_xyz = content.point_offsets_xyz;
}

ContentViews MakeViews(const ModelContent& content) { return ContentViews(content); }

}  // namespace cpfloc
