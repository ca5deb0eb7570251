// Ground-truth trajectories of a track file's query points.
#include "libcore/trackeval/oracle_tracks.hpp"

#include <opencv2/core.hpp>

#include "formats/store/store.hpp"
#include "libcore/base/error.hpp"
#include "libcore/perception/track_file.hpp"
#include "libcore/perception/track_stage.hpp"
#include "libcore/sim/ground_truth.hpp"
#include "libcore/sim/surface_point.hpp"

namespace histpol::trackeval {
namespace fs = std::filesystem;

namespace {

// The object-frame point under a query pixel, or under the object's nearest pixel.
std::pair<int, sim::Vec3> identify(sim::GroundTruthEpisode& gt, int object, double u, double v, bool& relocated,
                                   const std::string& where) {
  std::vector<cv::Point> pixels;
  cv::findNonZero(gt.render(0).ids == (object + 1), pixels);
  const auto hit = sim::surface_point_near([&](int x, int y) { return gt.locate_pixel(0, x, y); }, object, u, v, pixels, relocated);
  if (!hit)
    throw Error("object '" + gt.object(object).name + "' is not visible on the first frame, so it has no oracle track",
                ErrorContext{where, 0, "objects", "track only objects visible on the first frame"});
  return *hit;
}

}  // namespace

OracleSummary write_oracle_tracks(const OracleOptions& o) {
  if (o.variant == o.source_variant)
    throw Error("the oracle variant must differ from its source ('" + o.variant + "')", ErrorContext{"", {}, "variant", "use e.g. gt"});
  OracleSummary summary;
  const store::Store st = store::Store::open(o.store);
  for (const std::string& name : o.episodes.empty() ? st.episode_names() : o.episodes) {
    const store::Episode ep = st.episode(name);
    const fs::path source_path = perception::track_file_path(ep.dir(), o.source_variant);
    const perception::TrackSet source = perception::read_tracks(source_path);
    const fs::path gt_dir = perception::ground_truth_dir_for(o.ground_truth, ep.meta().source, name);
    sim::GroundTruthEpisode gt = sim::GroundTruthEpisode::load(gt_dir);
    if (gt.num_frames() != source.frames)
      throw Error("ground truth has " + std::to_string(gt.num_frames()) + " frames, tracks " + std::to_string(source.frames),
                  ErrorContext{gt_dir.string(), {}, {}, "use the store ingested from this recording"});
    const int N = source.num_objects(), K = source.points_per_object;
    std::vector<std::pair<int, sim::Vec3>> ids;
    for (int n = 0; n < N; ++n) {
      const int object = gt.find(source.objects[static_cast<size_t>(n)]);
      if (object < 0)
        throw Error("tracked object '" + source.objects[static_cast<size_t>(n)] + "' is not in the ground truth",
                    ErrorContext{source_path.string(), {}, "objects", "oracle tracks need objects selected by name (ground-truth masks or prompts)"});
      for (int k = 0; k < K; ++k) {
        const size_t q = (static_cast<size_t>(n) * K + static_cast<size_t>(k)) * 2;
        bool relocated = false;
        ids.push_back(identify(gt, object, source.query_px[q], source.query_px[q + 1], relocated, source_path.string()));
        summary.relocated_points += relocated;
      }
    }
    perception::TrackSet out = source;
    for (int t = 0; t < source.frames; ++t)
      for (int n = 0; n < N; ++n)
        for (int k = 0; k < K; ++k) {
          const auto& [object, local] = ids[static_cast<size_t>(n) * K + static_cast<size_t>(k)];
          const sim::PointState s = gt.point_state(t, object, local);
          const size_t i = out.index(n, k, t);
          for (int c = 0; c < 3; ++c) {
            out.points[i * 3 + c] = static_cast<float>(s.p_base[c]);
            out.points_cam[i * 3 + c] = static_cast<float>(s.p_cam[c]);
          }
          out.visible[i] = s.visible ? 1 : 0;
        }
    out.tracker["oracle"] = true;
    out.tracker["oracle_source"] = o.source_variant;
    out.config_hash = source.config_hash + "-oracle";
    perception::write_tracks(perception::track_file_path(ep.dir(), o.variant), out);
    ++summary.episodes;
    summary.points += N * K;
  }
  return summary;
}

}  // namespace histpol::trackeval
