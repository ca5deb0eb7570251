// The ingest stage: Options in, Summary out (the CLI only maps flags and prints the summary).
//
// Sources: the RISE / RH20T image layout (calib/<ts>/*.npy pickled dicts, per-frame PNG and NPY
// files) and the RH20T release layout (colour/depth mp4, pickled timestamp and transformed
// dicts). See docs/formats.md.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace histpol::ingest {

struct IngestOptions {
  std::filesystem::path source;
  std::filesystem::path out;
  std::string format = "auto";            // auto | rise | rh20t
  int jobs = 2;                           // worker threads for frame I/O
  std::vector<std::string> cameras;       // empty: every camera the calibration knows
  bool skip_bad = false;                  // ingest good episodes, list bad ones
  bool force = false;                     // re-ingest episodes already in the store
  bool progress = true;
  int64_t sync_tolerance_ms = 100;
  std::string inhand_serial = "043322070878";            // RISE's in-hand camera
  std::map<std::string, double> depth_scale_overrides;   // serial -> units per metre
  std::string robot = "flexiv-rizon4";
};

struct BadEpisode {
  std::string name;
  std::string reason;
};

struct IngestSummary {
  std::string format;                     // the resolved format
  int episodes_found = 0;
  int episodes_written = 0;
  int episodes_already_present = 0;       // skipped: already in the store (re-run)
  std::vector<BadEpisode> bad;
  int64_t frames_written = 0;
  std::map<std::string, int64_t> dropped; // reason -> frames
  std::vector<std::string> notes;         // e.g. intrinsics rescaled to the frame size
  double elapsed_s = 0;
  double frames_per_s() const { return elapsed_s > 0 ? frames_written / elapsed_s : 0; }
};

// Throws histpol::Error on the first bad episode unless skip_bad is set.
IngestSummary run_ingest(const IngestOptions& options);

// Depth units per metre for a camera serial: RealSense D400 serials (all digits) store mm
// (1000); L515 serials start with 'f' and store quarter-mm (4000). Overrides win; anything
// else is an "unknown depth scale" error.
double depth_scale_for(const std::string& serial, const std::map<std::string, double>& overrides);

}  // namespace histpol::ingest
