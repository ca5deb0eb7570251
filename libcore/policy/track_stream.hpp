// Streaming inference of the track encoder for deployment (performance-notes.md, "History
// grows; per-step cost need not"). The history only grows at its end, so the embedding of a
// completed patch never changes and the query's attention over patches can be kept as an online
// softmax per track and head: a running maximum score, a running sum of weights and a running
// weighted sum of embeddings. A query then costs O(new patches + 1) per track, whatever the
// history length; only the last, partial patch is recomputed. The result equals
// TrackEncoder::forward on the full history (tested to float tolerance).
#pragma once

#include <vector>

#include "libcore/policy/track_encoder.hpp"

namespace histpol::policy {

class TrackEncoderStream {
 public:
  explicit TrackEncoderStream(const TrackEncoder& encoder);
  void reset();
  // displacement [num_tracks, frames, 3] row-major (the encoder's input frames, as in a sample)
  // -> track tokens [num_tracks, dim]. When the history is not an extension of the previous
  // call's (a new trial, or changed frames), the stream starts over. Only frames before
  // `stable_frames` (default: all) are final: patches reaching past it (track.lag_fill "hold"'s
  // held frames, which become tracked ones later) are encoded at every call, never committed.
  ag::Tensor encode(const float* displacement, int64_t num_tracks, int64_t frames, int64_t stable_frames = -1);
  int64_t committed_patches() const { return committed_; }

 private:
  // Embeddings of `count` patches starting at patch index `first` of every track: [T*count, d].
  ag::Tensor embed(const float* displacement, int64_t frames, int64_t first, int64_t count) const;
  bool extends_previous(const float* displacement, int64_t num_tracks, int64_t frames) const;

  const TrackEncoder& encoder_;
  int64_t dim_, heads_, patch_;
  std::vector<float> u_;          // [H, d]: W_k,h^T q_h, the collapsed key projection
  double scale_;
  int64_t tracks_ = 0, committed_ = 0;
  std::vector<double> max_, sum_;  // [T, H]
  std::vector<double> acc_;        // [T, H, d]
  std::vector<float> last_patch_;  // the frames of each track's last committed patch, [T, P, 3]
};

}  // namespace histpol::policy
