// Deploy report JSON and the Table I-style text table.
#include "libcore/runtime/report.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <map>

#include "libcore/base/atomic_file.hpp"
#include "libcore/base/error.hpp"
#include "libcore/sim/significance.hpp"

namespace histpol::runtime {
namespace {

// A report's row in the tables: its label, or the policy name when it has none.
// A row scored with the grasp assist or under slips says so wherever it is printed: neither is the benchmark.
std::string row_name(const DeployReport& r) {
  std::string name = r.label.empty() ? r.policy : r.label;
  if (r.grasp_assist_m > 0)
    name += " [grasp assist " + std::to_string(static_cast<int>(std::lround(1000.0 * r.grasp_assist_m))) + " mm]";
  if (r.slip_probability > 0) {
    char buf[32];
    std::snprintf(buf, sizeof buf, " [slip %g]", r.slip_probability);
    name += buf;
  }
  return name;
}

// Successful trials: counted from the per-trial records, or from SR x trials without them.
int successes(const DeployReport& r) {
  if (static_cast<int>(r.trials.size()) == r.metrics.trials)
    return static_cast<int>(std::count_if(r.trials.begin(), r.trials.end(), [](const TrialReport& t) { return t.success; }));
  return static_cast<int>(std::lround(r.metrics.sr * r.metrics.trials));
}

constexpr const char* kFormat = "histpol-deploy-report";
constexpr int kFormatVersion = 1;

nlohmann::json metrics_json(const sim::Metrics& m) {
  return {{"trials", m.trials}, {"sr", m.sr}, {"da", m.da}, {"al", m.al}, {"accumulated_sr", m.accumulated_sr},
          {"decisions_made", m.decisions_made}, {"decisions_correct", m.decisions_correct}};
}

sim::Metrics metrics_from(const nlohmann::json& j) {
  sim::Metrics m;
  m.trials = j.at("trials");
  m.sr = j.at("sr");
  m.da = j.at("da");
  m.al = j.at("al");
  m.accumulated_sr = j.at("accumulated_sr").get<std::vector<double>>();
  m.decisions_made = j.at("decisions_made");
  m.decisions_correct = j.at("decisions_correct");
  return m;
}

nlohmann::json trial_json(const TrialReport& t) {
  nlohmann::json d = nlohmann::json::array();
  for (const auto& r : t.decisions)
    d.push_back({{"decision", "D" + std::to_string(r.index)}, {"index", r.index}, {"choice", r.choice}, {"correct", r.correct},
                 {"frame", r.frame}});
  nlohmann::json g = nlohmann::json::array();
  for (const auto& a : t.grasp_attempts) {
    const sim::Vec3 mm = 1000.0 * a.offset_tcp_m, base_mm = 1000.0 * a.offset_base_m;
    g.push_back({{"frame", a.frame}, {"object", a.object}, {"object_name", a.object_name},
                 {"offset_tcp_mm", {mm.x(), mm.y(), mm.z()}}, {"offset_base_mm", {base_mm.x(), base_mm.y(), base_mm.z()}},
                 {"yaw_error_deg", a.yaw_error_deg}, {"along_handle_mm", 1000.0 * a.along_handle_m}, {"grasped", a.grasped},
                 {"assisted", a.assisted}});
  }
  nlohmann::json layout = nlohmann::json::array();
  for (const auto& o : t.objects_at_start)
    layout.push_back({{"name", o.name}, {"position_m", {o.position_m.x(), o.position_m.y(), o.position_m.z()}}});
  nlohmann::json pours = nlohmann::json::array();
  for (const auto& p : t.pours) {
    const sim::Vec3 mm = 1000.0 * p.offset_m;
    pours.push_back({{"frame", p.frame}, {"tool", p.tool}, {"caught", p.caught}, {"container", p.container},
                     {"offset_mm", {mm.x(), mm.y(), mm.z()}}, {"opening_radius_mm", 1000.0 * p.opening_radius_m}});
  }
  nlohmann::json placements = nlohmann::json::array();
  for (const auto& p : t.placements) {
    const sim::Vec3 mm = 1000.0 * p.offset_m;
    placements.push_back({{"frame", p.frame}, {"object", p.object}, {"support", p.support}, {"nearest", p.nearest},
                          {"offset_mm", {mm.x(), mm.y(), mm.z()}}});
  }
  nlohmann::json dips = nlohmann::json::array();
  for (const auto& dip : t.dips) {
    const sim::Vec3 mm = 1000.0 * dip.blade_m, zone = 1000.0 * dip.zone_m;
    dips.push_back({{"frame", dip.frame}, {"loaded", dip.loaded}, {"blade_mm", {mm.x(), mm.y(), mm.z()}},
                    {"zone_mm", {zone.x(), zone.y(), zone.z()}}});
  }
  return {{"seed", t.seed}, {"success", t.success}, {"num_decisions", t.num_decisions}, {"decisions", d}, {"grasp_attempts", g},
          {"pours", pours}, {"placements", placements}, {"dips", dips}, {"timed_out", t.timed_out}, {"objects_at_start", layout},
          {"frames", t.frames}, {"preload_frames", t.preload_frames}, {"queries", t.queries}, {"lag_mean", t.lag_mean},
          {"lag_max", t.lag_max}, {"safety", t.safety.to_json()}};
}

TrialReport trial_from(const nlohmann::json& j) {
  const auto vec3_m = [](const nlohmann::json& mm) -> sim::Vec3 {  // a value, not an Eigen expression
    const auto v = mm.get<std::array<double, 3>>();
    return sim::Vec3(v[0], v[1], v[2]) / 1000.0;
  };
  TrialReport t;
  t.seed = j.at("seed");
  t.success = j.at("success");
  t.num_decisions = j.at("num_decisions");
  for (const auto& d : j.at("decisions"))
    t.decisions.push_back({d.at("index").get<int>(), d.at("choice").get<std::string>(), d.at("correct").get<bool>(),
                           d.at("frame").get<int>()});
  if (j.contains("grasp_attempts"))  // absent in reports written before it existed
    for (const auto& g : j.at("grasp_attempts")) {
      sim::GraspAttempt a;
      a.frame = g.at("frame");
      a.object = g.at("object");
      a.object_name = g.at("object_name");
      a.offset_tcp_m = vec3_m(g.at("offset_tcp_mm"));
      if (g.contains("offset_base_mm"))  // absent in reports written before it existed
        a.offset_base_m = vec3_m(g.at("offset_base_mm"));
      a.yaw_error_deg = g.at("yaw_error_deg");
      a.grasped = g.at("grasped");
      a.assisted = g.value("assisted", false);  // absent in reports written before the grasp assist existed
      a.along_handle_m = g.value("along_handle_mm", 0.0) / 1000.0;  // likewise before it was recorded
      t.grasp_attempts.push_back(a);
    }
  if (j.contains("pours"))  // likewise
    for (const auto& q : j.at("pours")) {
      sim::PourRecord p;
      p.frame = q.at("frame");
      p.tool = q.at("tool");
      p.caught = q.at("caught");
      p.container = q.at("container");
      p.offset_m = vec3_m(q.at("offset_mm"));
      p.opening_radius_m = q.at("opening_radius_mm").get<double>() / 1000.0;
      t.pours.push_back(p);
    }
  if (j.contains("placements"))  // likewise
    for (const auto& q : j.at("placements"))
      t.placements.push_back({q.at("frame").get<int>(), q.at("object").get<std::string>(), q.at("support").get<std::string>(),
                              q.at("nearest").get<std::string>(), vec3_m(q.at("offset_mm"))});
  if (j.contains("dips"))  // likewise
    for (const auto& q : j.at("dips"))
      t.dips.push_back({q.at("frame").get<int>(), q.at("loaded").get<bool>(), vec3_m(q.at("blade_mm")), vec3_m(q.at("zone_mm"))});
  t.timed_out = j.value("timed_out", false);  // likewise
  if (j.contains("objects_at_start"))           // likewise
    for (const auto& o : j.at("objects_at_start")) {
      const auto p = o.at("position_m").get<std::array<double, 3>>();
      t.objects_at_start.push_back({o.at("name").get<std::string>(), sim::Vec3(p[0], p[1], p[2])});
    }
  t.frames = j.at("frames");
  t.preload_frames = j.at("preload_frames");
  t.queries = j.at("queries");
  t.lag_mean = j.at("lag_mean");
  t.lag_max = j.at("lag_max");
  t.safety = SafetyCounters::from_json(j.at("safety"));
  return t;
}

// Written for readers of the JSON; read_report recomputes it from the trials.
nlohmann::json grasps_json(const sim::GraspSummary& g) {
  auto xyz = [](const sim::Vec3& v) { return nlohmann::json{v.x(), v.y(), v.z()}; };
  return {{"attempts", g.attempts}, {"grasped", g.grasped}, {"trials_without_attempt", g.trials_without_attempt},
          {"first_attempts", g.first_attempts}, {"first_grasped", g.first_grasped},
          {"assisted", g.assisted}, {"first_assisted", g.first_assisted},
          {"first_mean_offset_tcp_mm", xyz(g.first_mean_offset_mm)}, {"first_sd_offset_tcp_mm", xyz(g.first_sd_offset_mm)},
          {"first_missed_outside", {{"x", g.first_out_x}, {"y", g.first_out_y}, {"z", g.first_out_z}, {"yaw", g.first_out_yaw}}}};
}

nlohmann::json pours_json(const sim::PourSummary& p) {
  const sim::Vec3 &m = p.mean_offset_mm, &sd = p.sd_offset_mm;
  return {{"pours", p.pours}, {"caught", p.caught}, {"caught_by", p.caught_by}, {"trials_without_pour", p.trials_without_pour},
          {"mean_offset_mm", {m.x(), m.y(), m.z()}}, {"sd_offset_mm", {sd.x(), sd.y(), sd.z()}},
          {"mean_miss_distance_mm", p.mean_miss_distance_mm}};
}

nlohmann::json placements_json(const sim::PlacementSummary& p) {
  return {{"placements", p.placements}, {"on_table", p.on_table}, {"landed_on", p.landed_on},
          {"table_mean_distance_mm", p.table_mean_distance_mm}, {"table_sd_distance_mm", p.table_sd_distance_mm}};
}

nlohmann::json dips_json(const sim::DipSummary& d) {
  const sim::Vec3 &m = d.missed_mean_blade_mm, &sd = d.missed_sd_blade_mm;
  return {{"dips", d.dips}, {"loaded", d.loaded}, {"trials_with_dip", d.trials_with_dip},
          {"missed_mean_blade_mm", {m.x(), m.y(), m.z()}}, {"missed_sd_blade_mm", {sd.x(), sd.y(), sd.z()}},
          {"missed_outside", {{"x", d.out_x}, {"y", d.out_y}, {"z", d.out_z}}}};
}

nlohmann::json decisions_json(const sim::DecisionSummary& d) {
  nlohmann::json points = nlohmann::json::array();
  for (size_t k = 0; k < d.points.size(); ++k) {
    const sim::DecisionPointTally& p = d.points[k];
    points.push_back({{"decision", "D" + std::to_string(k + 1)}, {"made", p.made}, {"correct", p.correct},
                      {"wrong_choices", p.wrong_choices}, {"pending_at_time_out", p.pending_at_time_out}});
  }
  return {{"points", points}, {"pending_at_time_out", d.pending_at_time_out}, {"da_time_outs_wrong", d.da_time_outs_wrong()}};
}

std::string percent(double x) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%.0f%%", 100.0 * x);
  return buf;
}

std::string fixed2(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f", x);
  return buf;
}

std::string pad_left(const std::string& s, size_t width) { return s.size() >= width ? s : std::string(width - s.size(), ' ') + s; }
std::string pad_right(const std::string& s, size_t width) { return s.size() >= width ? s : s + std::string(width - s.size(), ' '); }

}  // namespace

sim::GraspSummary DeployReport::grasps() const {
  std::vector<std::vector<sim::GraspAttempt>> per_trial;
  for (const auto& t : trials) per_trial.push_back(t.grasp_attempts);
  return sim::summarize_grasps(per_trial);
}

sim::DecisionSummary DeployReport::decision_summary() const {
  std::vector<sim::TrialDecisions> per_trial;
  for (const auto& t : trials) per_trial.push_back({t.num_decisions, t.decisions, t.timed_out});
  return sim::summarize_decisions(per_trial);
}

int DeployReport::timed_out_trials() const {
  return static_cast<int>(std::count_if(trials.begin(), trials.end(), [](const TrialReport& t) { return t.timed_out; }));
}

sim::PourSummary DeployReport::pour_summary() const {
  std::vector<std::vector<sim::PourRecord>> per_trial;
  for (const auto& t : trials) per_trial.push_back(t.pours);
  return sim::summarize_pours(per_trial);
}

sim::PlacementSummary DeployReport::placement_summary() const {
  std::vector<std::vector<sim::PlacementRecord>> per_trial;
  for (const auto& t : trials) per_trial.push_back(t.placements);
  return sim::summarize_placements(per_trial);
}

sim::DipSummary DeployReport::dip_summary() const {
  std::vector<std::vector<sim::DipRecord>> per_trial;
  for (const auto& t : trials) per_trial.push_back(t.dips);
  return sim::summarize_dips(per_trial);
}

nlohmann::json DeployReport::to_json() const {
  nlohmann::json trials_json = nlohmann::json::array();
  for (const auto& t : trials) trials_json.push_back(trial_json(t));
  return {{"format", kFormat}, {"format_version", kFormatVersion}, {"label", label}, {"policy", policy}, {"bundle", bundle},
          {"task", task}, {"tracking", tracking}, {"track_step", track_step}, {"latency_frames", latency_frames},
          {"lag_fill", lag_fill}, {"act_latent", act_latent},
          {"inference_every", inference_every}, {"ensemble", ensemble}, {"preload", preload}, {"seed", seed},
          {"max_episode_s", max_episode_s}, {"grasp_assist_m", grasp_assist_m}, {"slip_probability", slip_probability}, {"depth_noise", depth_noise}, {"metrics", metrics_json(metrics)}, {"policy_hz", policy_hz}, {"tracker_hz", tracker_hz},
          {"runtime_hz", runtime_hz}, {"lag_frames", {{"mean", lag_mean}, {"max", lag_max}}}, {"queries", queries},
          {"steps", steps}, {"frames", frames}, {"rejected_chunks", rejected_chunks}, {"starved_steps", starved_steps},
          {"missing_frames", missing_frames}, {"safety", safety.to_json()}, {"grasps", grasps_json(grasps())},
          {"pours", pours_json(pour_summary())}, {"placements", placements_json(placement_summary())},
          {"dips", dips_json(dip_summary())}, {"decisions", decisions_json(decision_summary())},
          {"elapsed_s", elapsed_s}, {"trials", trials_json}};
}

DeployReport DeployReport::from_json(const nlohmann::json& j) {
  if (!j.is_object() || j.value("format", "") != kFormat)
    throw Error("not a histpol deploy report", ErrorContext{"", {}, "format", "pass a file written by histpol deploy --report"});
  if (j.value("format_version", 0) != kFormatVersion)
    throw Error("unsupported deploy report version", ErrorContext{"", {}, "format_version", {}});
  try {
    DeployReport r;
    r.label = j.at("label");
    r.policy = j.at("policy");
    r.bundle = j.at("bundle");
    r.task = j.at("task");
    r.tracking = j.at("tracking");
    r.track_step = j.at("track_step");
    r.latency_frames = j.at("latency_frames");
    r.lag_fill = j.value("lag_fill", "truncate");  // absent in reports written before it existed
    r.act_latent = j.value("act_latent", "");       // likewise
    r.inference_every = j.at("inference_every");
    r.ensemble = j.at("ensemble");
    r.preload = j.at("preload");
    r.seed = j.at("seed");
    r.max_episode_s = j.value("max_episode_s", 0.0);  // absent in reports written before it existed
    r.grasp_assist_m = j.value("grasp_assist_m", 0.0);  // likewise
    r.slip_probability = j.value("slip_probability", 0.0);  // likewise
    r.depth_noise = j.value("depth_noise", false);      // likewise
    r.metrics = metrics_from(j.at("metrics"));
    r.policy_hz = j.at("policy_hz");
    r.tracker_hz = j.at("tracker_hz");
    r.runtime_hz = j.at("runtime_hz");
    r.lag_mean = j.at("lag_frames").at("mean");
    r.lag_max = j.at("lag_frames").at("max");
    r.queries = j.at("queries");
    r.steps = j.at("steps");
    r.frames = j.at("frames");
    r.rejected_chunks = j.at("rejected_chunks");
    r.starved_steps = j.at("starved_steps");
    r.missing_frames = j.at("missing_frames");
    r.safety = SafetyCounters::from_json(j.at("safety"));
    r.elapsed_s = j.at("elapsed_s");
    r.grasps_recorded = j.contains("grasps");
    r.pours_recorded = j.contains("pours");
    r.placements_recorded = j.contains("placements");
    r.timeouts_recorded = !j.at("trials").empty() && j.at("trials").front().contains("timed_out");
    for (const auto& t : j.at("trials")) r.trials.push_back(trial_from(t));
    return r;
  } catch (const nlohmann::json::exception& e) {
    throw Error(std::string("malformed deploy report: ") + e.what(), ErrorContext{"", {}, "report", {}});
  }
}

void write_report(const std::filesystem::path& path, const DeployReport& r) {
  write_file_atomic(path, r.to_json().dump(2) + "\n");
}

DeployReport read_report(const std::filesystem::path& path) {
  try {
    return DeployReport::from_json(nlohmann::json::parse(read_file(path)));
  } catch (const nlohmann::json::exception& e) {
    throw Error(std::string("invalid JSON: ") + e.what(), in_file(path.string()));
  } catch (const Error& e) {
    throw e.with_context(in_file(path.string()));
  }
}

std::string format_table(const std::vector<DeployReport>& reports) {
  std::vector<std::string> rows, tasks;
  std::map<std::string, int> decisions;  // per task: the most decision points any report has
  std::map<std::pair<std::string, std::string>, const DeployReport*> cell;
  for (const DeployReport& r : reports) {
    const std::string row = row_name(r);
    if (std::find(rows.begin(), rows.end(), row) == rows.end()) rows.push_back(row);
    if (std::find(tasks.begin(), tasks.end(), r.task) == tasks.end()) tasks.push_back(r.task);
    decisions[r.task] = std::max(decisions[r.task], static_cast<int>(r.metrics.accumulated_sr.size()));
    cell[{row, r.task}] = &r;  // a later report of the same policy and task replaces an earlier one
  }
  constexpr size_t kCol = 6;
  size_t name_width = 6;  // "Method"
  for (const auto& r : rows) name_width = std::max(name_width, r.size());
  // Column headers per task: SR DA AL D1..Dn.
  std::vector<std::vector<std::string>> headers;
  for (const auto& t : tasks) {
    std::vector<std::string> h = {"SR", "DA", "AL"};
    for (int k = 1; k <= decisions[t]; ++k) h.push_back("D" + std::to_string(k));
    headers.push_back(h);
  }
  std::string line1 = pad_right("", name_width), line2 = pad_right("Method", name_width), rule(name_width, '-');
  for (size_t i = 0; i < tasks.size(); ++i) {
    const size_t width = headers[i].size() * kCol;
    const std::string title = tasks[i] + (decisions[tasks[i]] ? "  (acc. SR at D1..D" + std::to_string(decisions[tasks[i]]) + ")" : "");
    line1 += " | " + pad_right(title, width);
    line2 += " | ";
    for (const auto& h : headers[i]) line2 += pad_left(h, kCol);
    rule += "-+-" + std::string(std::max(width, title.size()), '-');
    if (title.size() > width) line2 += std::string(title.size() - width, ' ');
  }
  auto trimmed = [](std::string s) { return s.erase(s.find_last_not_of(' ') + 1); };
  std::string out = trimmed(line1) + "\n" + trimmed(line2) + "\n" + rule + "\n";
  for (const auto& row : rows) {
    std::string line = pad_right(row, name_width);
    for (size_t i = 0; i < tasks.size(); ++i) {
      const auto it = cell.find({row, tasks[i]});
      const size_t width = headers[i].size() * kCol;
      const std::string title = tasks[i] + (decisions[tasks[i]] ? "  (acc. SR at D1..D" + std::to_string(decisions[tasks[i]]) + ")" : "");
      std::string cells;
      for (size_t c = 0; c < headers[i].size(); ++c) {
        std::string v = "-";
        if (it != cell.end()) {
          const sim::Metrics& m = it->second->metrics;
          if (c == 0) v = percent(m.sr);
          else if (c == 1) v = m.decisions_made > 0 ? percent(m.da) : "n/a";  // no trial reached a decision
          else if (c == 2) v = fixed2(m.al);
          else if (c - 3 < m.accumulated_sr.size()) v = percent(m.accumulated_sr[c - 3]);
        }
        cells += pad_left(v, kCol);
      }
      line += " | " + pad_right(cells, std::max(width, title.size()));
    }
    out += trimmed(line) + "\n";
  }
  return out;
}

namespace {

// The execution lines under a report's runtime line; each is empty for reports or tasks without
// that record (tasks that never pour, reports written before placements, scenes without a bin).
std::string pours_line(const DeployReport& r) {
  const sim::PourSummary p = r.pour_summary();
  if (!r.pours_recorded || p.pours == 0) return "";
  const sim::Vec3 &m = p.mean_offset_mm, &sd = p.sd_offset_mm;
  std::string by;
  for (const auto& [container, n] : p.caught_by) by += (by.empty() ? " (" : ", ") + container + " " + std::to_string(n);
  if (!by.empty()) by += ")";
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "  pours: %d of %d caught by a container%s, %d trials never poured; spout from the nearest rim's centre "
                "(%.0f, %.0f, %.0f) +- (%.0f, %.0f, %.0f) mm, misses %.0f mm beyond the opening on average\n",
                p.caught, p.pours, by.c_str(), p.trials_without_pour, m.x(), m.y(), m.z(), sd.x(), sd.y(), sd.z(),
                p.mean_miss_distance_mm);
  return buf;
}

std::string placements_line(const DeployReport& r) {
  const sim::PlacementSummary p = r.placement_summary();
  if (!r.placements_recorded || p.placements == 0) return "";
  std::string on;
  for (const auto& [support, n] : p.landed_on) on += (on.empty() ? "" : ", ") + support + " " + std::to_string(n);
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "  placements: %d (on %s); those on the table %.0f +- %.0f mm from the nearest object standing on it\n",
                p.placements, on.c_str(), p.table_mean_distance_mm, p.table_sd_distance_mm);
  return buf;
}

// Each decision point's right / reached, with what the wrong ones chose; then the decisions
// the clock left pending and the DA that counts them wrong (docs/metrics.md).
std::string decisions_line(const DeployReport& r) {
  const sim::DecisionSummary d = r.decision_summary();
  if (r.trials.empty() || d.points.empty()) return "";
  std::string line = "  decisions:";
  for (size_t k = 0; k < d.points.size(); ++k) {
    const sim::DecisionPointTally& p = d.points[k];
    line += (k ? ", D" : " D") + std::to_string(k + 1) + " " + std::to_string(p.correct) + "/" + std::to_string(p.made);
    std::string wrong;
    for (const auto& [choice, n] : p.wrong_choices) wrong += (wrong.empty() ? "" : ", ") + choice + " " + std::to_string(n);
    if (!wrong.empty()) line += " (" + wrong + ")";
  }
  line += " right";
  if (!r.timeouts_recorded) return line + "\n";
  line += "; " + std::to_string(d.pending_at_time_out) + " pending at a time-out";
  if (d.pending_at_time_out == 0) return line + "\n";
  std::string where;
  for (size_t k = 0; k < d.points.size(); ++k)
    if (d.points[k].pending_at_time_out)
      where += (where.empty() ? "" : ", ") + ("D" + std::to_string(k + 1)) + " " + std::to_string(d.points[k].pending_at_time_out);
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.1f%%", 100.0 * d.da_time_outs_wrong());
  return line + " (" + where + "); DA with them counted wrong " + buf + "\n";
}

std::string scoops_line(const DeployReport& r) {
  const sim::DipSummary d = r.dip_summary();
  if (!r.placements_recorded || d.dips == 0) return "";
  char buf[512];
  std::snprintf(buf, sizeof buf, "  scoops: %d dips into the candy bin in %d trials, %d loaded", d.dips, d.trials_with_dip,
                d.loaded);
  std::string line = buf;
  if (d.loaded < d.dips) {
    const sim::Vec3 &m = d.missed_mean_blade_mm, &sd = d.missed_sd_blade_mm;
    std::snprintf(buf, sizeof buf,
                  "; the empty ones' blade at (%.0f, %.0f, %.0f) +- (%.0f, %.0f, %.0f) mm in the bin's frame, "
                  "outside x/y/z %d/%d/%d",
                  m.x(), m.y(), m.z(), sd.x(), sd.y(), sd.z(), d.out_x, d.out_y, d.out_z);
    line += buf;
  }
  return line + "\n";
}

}  // namespace

std::string format_runtime_lines(const std::vector<DeployReport>& reports) {
  std::string out;
  for (const DeployReport& r : reports) {
    char buf[512];
    const SafetyCounters& s = r.safety;
    // Trials the clock ended while the robot still acted: their pending decision went unjudged.
    const std::string timeouts = r.timeouts_recorded ? "; " + std::to_string(r.timed_out_trials()) + " timed out" : "";
    const std::string inputs = r.lag_fill + (r.act_latent.empty() ? "" : ", latent " + r.act_latent);
    std::snprintf(buf, sizeof buf,
                  "%s on %s (%d trials, %s tracking): policy %.1f Hz, tracker %.1f Hz, runtime %.1f Hz; lag %.2f frames mean, "
                  "%lld max (%s); safety: %lld clips, %lld/%lld/%lld translation/rotation/gripper limits, %lld NaN holds, "
                  "%lld watchdog holds%s\n",
                  row_name(r).c_str(), r.task.c_str(), r.metrics.trials, r.tracking.c_str(),
                  r.policy_hz, r.tracker_hz, r.runtime_hz, r.lag_mean, static_cast<long long>(r.lag_max), inputs.c_str(),
                  static_cast<long long>(s.workspace_clips), static_cast<long long>(s.translation_limits),
                  static_cast<long long>(s.rotation_limits), static_cast<long long>(s.gripper_limits),
                  static_cast<long long>(s.nan_holds), static_cast<long long>(s.watchdog_holds), timeouts.c_str());
    out += buf;
    out += decisions_line(r);
    const sim::GraspSummary g = r.grasps();
    if (!r.grasps_recorded) continue;
    const sim::Vec3 &m = g.first_mean_offset_mm, &sd = g.first_sd_offset_mm;
    const std::string assisted = r.grasp_assist_m > 0 ? " (" + std::to_string(g.assisted) + " only by the assist)" : "",
                      first_assisted = r.grasp_assist_m > 0 ? " (" + std::to_string(g.first_assisted) + " only by the assist)" : "";
    std::snprintf(buf, sizeof buf,
                  "  grasps: %d of %d attempts took an object%s, %d trials never closed; first attempts: %d of %d grasped%s, "
                  "offset in the TCP frame (%.0f, %.0f, %.0f) +- (%.0f, %.0f, %.0f) mm, misses outside x/y/z/yaw %d/%d/%d/%d\n",
                  g.grasped, g.attempts, assisted.c_str(), g.trials_without_attempt, g.first_grasped, g.first_attempts,
                  first_assisted.c_str(), m.x(), m.y(), m.z(), sd.x(), sd.y(), sd.z(), g.first_out_x, g.first_out_y,
                  g.first_out_z, g.first_out_yaw);
    out += buf;
    out += pours_line(r) + placements_line(r) + scoops_line(r);
  }
  return out;
}

std::string format_significance(const std::vector<DeployReport>& reports) {
  std::string out;
  std::map<std::string, const DeployReport*> first;  // per task
  for (const DeployReport& r : reports) {
    auto [it, is_first] = first.emplace(r.task, &r);
    if (is_first) continue;
    const DeployReport& ref = *it->second;
    const int a = successes(r), b = successes(ref);
    const sim::FisherTest t = sim::fisher_exact(a, r.metrics.trials, b, ref.metrics.trials);
    char buf[512];
    std::snprintf(buf, sizeof buf, "%s: %s SR %d/%d vs %s %d/%d: p = %.2g\n", r.task.c_str(), row_name(r).c_str(), a,
                  r.metrics.trials, row_name(ref).c_str(), b, ref.metrics.trials, t.two_sided);
    out += buf;
  }
  if (out.empty()) return out;
  return "SR against the first report of each task (Fisher's exact test, two-sided):\n" + out;
}

}  // namespace histpol::runtime
