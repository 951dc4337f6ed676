// cairn-map: build a map from KITTI-layout sessions into the embedded store
// and inspect it. The server's ingest will do the same over gRPC; this tool
// is the offline path and the demo's.
//
//   cairn-map build --store map.db --session ID --kitti DIR [builder/codec options]
//   cairn-map summary --store map.db
//   cairn-map export --store map.db --submap ID --out submap.ply
//   cairn-map dataset --kitti DIR --out submaps.bin [builder options]
//   cairn-map backup --store STORE --out backup.db        (online; STORE: a SQLite file or postgresql://...)
//   cairn-map restore --backup backup.db --store STORE    (into an empty store, or resume an interrupted one)
#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>
#include <optional>

#include "common/progress.h"
#include "io/kitti.h"
#include "io/ply.h"
#include "localize/place_map.h"
#include "ingest/ingest.h"
#include "store/copy_map.h"

using namespace cairn;

namespace {

struct BuildArgs {
  std::string store, session, name, sensor = "unknown", kitti;
  SubmapBuilderConfig builder;
  DracoEncodeConfig codec;
  PlaceConfig place;
  bool descriptors = true;
  size_t batch = 16;
  bool commit = true;
};

int Build(const BuildArgs& a) {
  auto seq = OpenKittiSequence(a.kitti);
  if (!seq) {
    std::fprintf(stderr, "cairn-map: %s\n", seq.error().c_str());
    return 2;
  }
  auto store = OpenStore({a.store});
  if (!store) {
    std::fprintf(stderr, "cairn-map: %s\n", store.error().c_str());
    return 2;
  }
  auto session = (*store)->CreateSession({a.session, a.name.empty() ? a.session : a.name, a.sensor});
  if (!session) {
    std::fprintf(stderr, "cairn-map: %s\n", session.error().c_str());
    return 2;
  }
  SubmapBuilder builder(a.builder);
  std::vector<SubmapRecord> batch;
  size_t stored = 0, present = 0;
  auto flush = [&]() -> bool {
    if (batch.empty()) return true;
    auto put = (*store)->PutSubmaps(batch);
    if (!put) {
      std::fprintf(stderr, "\ncairn-map: %s\n", put.error().c_str());
      return false;
    }
    for (auto o : *put) (o == PutOutcome::kStored ? stored : present)++;
    batch.clear();
    return true;
  };
  auto take = [&](std::vector<BuiltSubmap> built) -> bool {
    for (const auto& b : built) {
      auto rec = MakeSubmapRecord(b, a.session, a.codec, a.descriptors ? &a.place : nullptr);
      if (!rec) {
        std::fprintf(stderr, "\ncairn-map: submap %llu: %s\n", static_cast<unsigned long long>(b.sequence),
                     rec.error().c_str());
        return false;
      }
      batch.push_back(std::move(rec).value());
      if (batch.size() >= a.batch && !flush()) return false;
    }
    return true;
  };
  Progress progress("scans", seq->scan_paths.size());
  for (size_t i = 0; i < seq->scan_paths.size(); ++i) {
    auto scan = ReadKittiBin(seq->scan_paths[i]);
    if (!scan) {
      std::fprintf(stderr, "\ncairn-map: %s\n", scan.error().c_str());
      return 2;
    }
    const auto t_ns = static_cast<int64_t>(seq->times_s[i] * 1e9);
    if (!take(builder.Add(*scan, seq->lidar_poses[i], t_ns))) return 1;
    progress.Update(i + 1);
  }
  if (!take(builder.Finish()) || !flush()) return 1;
  if (a.commit) {
    if (auto st = (*store)->CommitSession(a.session); !st) {
      std::fprintf(stderr, "cairn-map: %s\n", st.error().c_str());
      return 1;
    }
  }
  std::printf("session %s: %zu submaps stored, %zu already present%s\n", a.session.c_str(), stored, present,
              a.commit ? ", committed" : " (left open)");
  return 0;
}

// Inspecting never creates a store: a mistyped SQLite path is an error.
bool Exists(const std::string& spec) {
  if (IsPostgresSpec(spec) || std::filesystem::exists(spec.rfind("sqlite:", 0) == 0 ? spec.substr(7) : spec))
    return true;
  std::fprintf(stderr, "cairn-map: no store file %s\n", spec.c_str());
  return false;
}

int Summary(const std::string& path) {
  if (!Exists(path)) return 2;
  auto store = OpenStore({path});
  if (!store) {
    std::fprintf(stderr, "cairn-map: %s\n", store.error().c_str());
    return 2;
  }
  auto sessions = (*store)->ListSessions();
  auto s = (*store)->Summary();
  if (!sessions || !s) {
    std::fprintf(stderr, "cairn-map: cannot read the store summary\n");
    return 1;
  }
  std::printf("store %s: %.1f MiB on disk\n", path.c_str(), s->file_bytes / 1048576.0);
  for (const auto& ss : *sessions) {
    SubmapFilter f;
    f.session_id = ss.id;
    f.include_uncommitted = true;
    auto subs = (*store)->ListSubmaps(f);
    uint64_t points = 0;
    if (subs)
      for (const auto& m : *subs) points += m.point_count;
    std::printf("  session %-24s %-9s sensor %-10s %6zu submaps %10llu points\n", ss.id.c_str(), ToString(ss.state),
                ss.sensor.c_str(), subs ? subs->size() : 0, static_cast<unsigned long long>(points));
  }
  const double raw = 16.0 * s->points;  // float32 x y z intensity
  std::printf("committed: %zu sessions, %zu submaps, %llu points\n", s->sessions_committed, s->submaps,
              static_cast<unsigned long long>(s->points));
  if (s->points > 0)
    std::printf("geometry: %.2f MiB, %.2f bits/point, %.1fx smaller than raw float32 xyz+intensity (%.1f MiB)\n",
                s->geometry_bytes / 1048576.0, 8.0 * s->geometry_bytes / s->points, raw / s->geometry_bytes,
                raw / 1048576.0);
  return 0;
}

int Export(const std::string& path, const std::string& id, const std::string& out) {
  if (!Exists(path)) return 2;
  auto store = OpenStore({path});
  if (!store) {
    std::fprintf(stderr, "cairn-map: %s\n", store.error().c_str());
    return 2;
  }
  auto rec = (*store)->GetSubmap(id);
  if (!rec) {
    std::fprintf(stderr, "cairn-map: %s\n", rec.error().c_str());
    return 2;
  }
  auto cloud = DecodeDraco(rec->geometry);
  if (!cloud) {
    std::fprintf(stderr, "cairn-map: %s\n", cloud.error().c_str());
    return 1;
  }
  const bool pcd = out.size() > 4 && out.substr(out.size() - 4) == ".pcd";
  const Status st = pcd ? WritePcd(out, *cloud) : WritePly(out, *cloud);
  if (!st) {
    std::fprintf(stderr, "cairn-map: %s\n", st.error().c_str());
    return 1;
  }
  std::printf("%s: %zu points (submap frame) -> %s\n", id.c_str(), cloud->size(), out.c_str());
  return 0;
}

// Training data for training/: the submaps of a session exactly as the
// learned descriptor sees them in the server (isolated returns removed,
// leveled, cropped; see LeveledPlaceCloud). Little-endian layout:
//   "CRNDSET1", u32 count, then per submap: f64 pose[12] (3x4 row-major,
//   submap -> map), f64 travel_m, u32 n, f32 xyz[n][3] (leveled submap frame).
int Dataset(const BuildArgs& a, const std::string& out) {
  auto seq = OpenKittiSequence(a.kitti);
  if (!seq) {
    std::fprintf(stderr, "cairn-map: %s\n", seq.error().c_str());
    return 2;
  }
  std::FILE* f = std::fopen(out.c_str(), "wb");
  if (!f) {
    std::fprintf(stderr, "cairn-map: cannot write %s\n", out.c_str());
    return 2;
  }
  uint32_t count = 0;
  std::fwrite("CRNDSET1", 1, 8, f);
  std::fwrite(&count, 4, 1, f);
  SubmapBuilder builder(a.builder);
  auto take = [&](const std::vector<BuiltSubmap>& built) {
    for (const auto& b : built) {
      const PointCloud c = LeveledPlaceCloud(b.cloud, a.place);
      double pose[13];
      const Eigen::Matrix<double, 3, 4> m = b.origin.matrix().topRows<3>();
      for (int r = 0; r < 3; ++r)
        for (int k = 0; k < 4; ++k) pose[r * 4 + k] = m(r, k);
      pose[12] = b.travel_m;
      const auto n = static_cast<uint32_t>(c.size());
      std::fwrite(pose, 8, 13, f);
      std::fwrite(&n, 4, 1, f);
      for (const auto& p : c.xyz) std::fwrite(p.data(), 4, 3, f);
      ++count;
    }
  };
  Progress progress("scans", seq->scan_paths.size());
  for (size_t i = 0; i < seq->scan_paths.size(); ++i) {
    auto scan = ReadKittiBin(seq->scan_paths[i]);
    if (!scan) {
      std::fprintf(stderr, "\ncairn-map: %s\n", scan.error().c_str());
      std::fclose(f);
      return 2;
    }
    take(builder.Add(*scan, seq->lidar_poses[i], static_cast<int64_t>(seq->times_s[i] * 1e9)));
    progress.Update(i + 1);
  }
  take(builder.Finish());
  std::fseek(f, 8, SEEK_SET);
  std::fwrite(&count, 4, 1, f);
  const bool ok = std::fclose(f) == 0;
  std::printf("%s: %u submaps\n", out.c_str(), count);
  return ok ? 0 : 1;
}

// backup and restore: the same copy, from a live store into a SQLite file
// and back (or between any two stores).
int Copy(const char* verb, const StoreConfig& from_config, const StoreConfig& to_config) {
  auto from = OpenStore(from_config);
  if (!from) {
    std::fprintf(stderr, "cairn-map %s: source: %s\n", verb, from.error().c_str());
    return 2;
  }
  auto to = OpenStore(to_config);
  if (!to) {
    std::fprintf(stderr, "cairn-map %s: target: %s\n", verb, to.error().c_str());
    return 2;
  }
  std::optional<Progress> progress;
  auto report = CopyMap(**from, **to, {}, [&](size_t done, size_t total) {
    if (!progress) progress.emplace("submaps", total);
    progress->Update(done);
  });
  if (!report) {
    std::fprintf(stderr, "cairn-map %s: %s\n", verb, report.error().c_str());
    return 1;
  }
  std::printf(
      "%s %s -> %s: %zu sessions copied, %zu already there, %zu open sessions left out; %zu submaps copied "
      "(%.1f MiB), %zu already there\n",
      verb, from_config.spec.c_str(), to_config.spec.c_str(), report->sessions_copied, report->sessions_already_there,
      report->sessions_open_skipped, report->submaps_copied, report->bytes / 1048576.0, report->submaps_already_there);
  auto check = (*to)->IntegrityCheck();
  if (!check || *check != "ok") {
    std::fprintf(stderr, "cairn-map %s: the target's integrity check failed: %s\n", verb,
                 check ? check->c_str() : check.error().c_str());
    return 1;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"cairn-map: build and inspect a Cairn map store"};
  app.require_subcommand(1);
  BuildArgs b;
  auto* build = app.add_subcommand("build", "build submaps from a KITTI-layout folder into a session");
  build->add_option("--store", b.store, "SQLite store file")->required();
  build->add_option("--session", b.session, "session id")->required();
  build->add_option("--name", b.name, "session name (default: the id)");
  build->add_option("--sensor", b.sensor, "sensor description");
  build->add_option("--kitti", b.kitti, "folder with velodyne/, poses.txt")->required()->check(CLI::ExistingDirectory);
  build->add_option("--spacing", b.builder.spacing_m, "metres of travel between submaps")->capture_default_str();
  build->add_option("--window", b.builder.window_m, "metres of travel merged per submap")->capture_default_str();
  build->add_option("--radius", b.builder.crop_radius_m, "crop radius, metres")->capture_default_str();
  build->add_option("--voxel", b.builder.voxel_m, "voxel size, metres")->capture_default_str();
  build->add_option("--max-error", b.codec.max_error_m, "Draco max position error, metres")->capture_default_str();
  build->add_option("--batch", b.batch, "submaps per store transaction")->capture_default_str();
  build->add_flag("!--no-commit", b.commit, "leave the session open");
  build->add_flag("!--no-descriptors", b.descriptors, "store geometry only (no place recognition)");
  std::string summary_store;
  auto* summary = app.add_subcommand("summary", "print sessions, submaps and compression figures");
  summary->add_option("--store", summary_store, "the store: a SQLite file or postgresql://...")->required();
  std::string export_store, export_id, export_out;
  auto* exp = app.add_subcommand("export", "decode one submap to a PLY or PCD file");
  exp->add_option("--store", export_store, "the store: a SQLite file or postgresql://...")->required();
  exp->add_option("--submap", export_id, "submap id")->required();
  exp->add_option("--out", export_out, "output .ply or .pcd")->required();
  BuildArgs d;
  std::string dataset_out;
  auto* ds = app.add_subcommand("dataset", "write a session's leveled submaps for training/");
  ds->add_option("--kitti", d.kitti, "folder with velodyne/, poses.txt")->required()->check(CLI::ExistingDirectory);
  ds->add_option("--out", dataset_out, "output file")->required();
  ds->add_option("--spacing", d.builder.spacing_m, "metres of travel between submaps")->capture_default_str();
  ds->add_option("--window", d.builder.window_m, "metres of travel merged per submap (0: single scans)")
      ->capture_default_str();
  ds->add_option("--radius", d.builder.crop_radius_m, "crop radius, metres")->capture_default_str();
  ds->add_option("--voxel", d.builder.voxel_m, "voxel size, metres")->capture_default_str();
  StoreConfig backup_from, backup_to, restore_from, restore_to;
  auto* backup = app.add_subcommand(
      "backup", "copy every committed session of a store into a SQLite file, online (servers keep running)");
  backup->add_option("--store", backup_from.spec, "the store: a SQLite file or postgresql://...")->required();
  backup->add_option("--store-schema", backup_from.pg_schema, "PostgreSQL schema of the map")->capture_default_str();
  backup->add_option("--out", backup_to.spec, "backup SQLite file (created; rerun to resume)")->required();
  auto* restore = app.add_subcommand("restore", "copy a backup into a store (empty, or an interrupted restore)");
  restore->add_option("--backup", restore_from.spec, "backup SQLite file")->required()->check(CLI::ExistingFile);
  restore->add_option("--store", restore_to.spec, "target store: a SQLite file or postgresql://...")->required();
  restore->add_option("--store-schema", restore_to.pg_schema, "PostgreSQL schema of the map")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  if (*backup) {
    if (IsPostgresSpec(backup_to.spec)) {
      std::fprintf(stderr, "cairn-map backup: --out is a SQLite file; to copy into PostgreSQL use restore\n");
      return 2;
    }
    return Copy("backup", backup_from, backup_to);
  }
  if (*restore) return Copy("restore", restore_from, restore_to);
  if (*build) return Build(b);
  if (*ds) return Dataset(d, dataset_out);
  if (*exp) return Export(export_store, export_id, export_out);
  return Summary(summary_store);
}
