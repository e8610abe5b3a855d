#include "build/reused_vocabulary.h"

#include "model/model.h"

namespace cpfloc {

void ReusedVocabulary::MoveVocabularyInto(ModelContent& content) {
  content.num_words = num_words;
  content.coarse_centroids = std::move(coarse_centroids);
  content.coarse_word_offsets = std::move(coarse_word_offsets);
  content.word_centroids = std::move(word_centroids);
}

StatusOr<ReusedVocabulary> LoadReusedVocabulary(const std::string& model_path) {
  const std::string context = "--vocabulary-from '" + model_path + "'";
  ModelOpenOptions open_options;
  open_options.build_image_point_index = false;  // only the vocabulary and embedding are read
  auto model = Model::Open(model_path, open_options);
  if (!model.ok()) return model.status().WithContext(context);
  const VocabularyView& vocabulary = (*model)->vocabulary();
  if (vocabulary.num_words == 0) {
    return InvalidArgumentError(context + ": the model has no vocabulary (0 words)");
  }
  ReusedVocabulary reused;
  reused.num_words = vocabulary.num_words;
  reused.coarse_centroids = vocabulary.CoarseCentroidsAsFloat();
  reused.coarse_word_offsets.assign(vocabulary.coarse_word_offsets.begin(),
                                    vocabulary.coarse_word_offsets.end());
  reused.word_centroids = vocabulary.WordCentroidsAsFloat();
  const HammingEmbeddingView& embedding = (*model)->hamming_embedding();
  reused.signature_bits = embedding.signature_bits;
  reused.projection_seed = (*model)->projection_seed();
  reused.projection.assign(embedding.projection.begin(), embedding.projection.end());
  return reused;
}

}  // namespace cpfloc
