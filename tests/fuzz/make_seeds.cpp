// Writes the seed corpus (tests/fuzz/corpus/<target>/): small valid inputs
// of every format, made by Cairn's own encoders and writers, so the fuzzer
// starts from the structure it must get past. Run by scripts/fuzz.sh
// --seeds; the output is committed.
#include <cstdio>
#include <filesystem>
#include <string>

#include "api/convert.h"
#include "camera/camera.h"
#include "camera/image_codec.h"
#include "codec/draco_codec.h"
#include "codec/packed_codec.h"
#include "io/kitti.h"
#include "io/pcd.h"
#include "io/ply.h"
#include "io/text.h"
#include "learned/learned_model.h"
#include "support/synthetic.h"

namespace fs = std::filesystem;
using namespace cairn;

namespace {

void Put(const fs::path& dir, const std::string& name, const std::string& bytes) {
  fs::create_directories(dir);
  (void)WriteFileBytes((dir / name).string(), bytes);
}

std::string Slurp(const fs::path& p) { return ReadFileBytes(p.string()).value(); }

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: make_seeds CORPUS_DIR\n");
    return 2;
  }
  const fs::path out = argv[1];
  const PointCloud cloud = testing::Street(300, 3);
  const std::string draco = EncodeDraco(cloud).value();
  // fuzz_draco / fuzz_latent: the first byte odd reseals the CRC.
  Put(out / "fuzz_draco", "street300", std::string(1, '\1') + draco);
  Put(out / "fuzz_draco", "street300_raw", std::string(1, '\0') + draco);
  Put(out / "fuzz_draco", "one_point", std::string(1, '\1') + EncodeDraco(testing::Street(1, 4)).value());
  // fuzz_packed: the same, for the packed scan codec.
  const std::string packed = EncodePacked(cloud).value();
  Put(out / "fuzz_packed", "street300", std::string(1, '\1') + packed);
  Put(out / "fuzz_packed", "street300_raw", std::string(1, '\0') + packed);
  Put(out / "fuzz_packed", "one_point", std::string(1, '\1') + EncodePacked(testing::Street(1, 4)).value());
  v1::QueryPlaceRequest pq;
  *pq.mutable_scan()->mutable_cloud() = api::PackedCloud(cloud).value();
  Put(out / "fuzz_requests", "query_packed", std::string(1, '\0') + pq.SerializeAsString());

  auto model = LoadLearnedModel(std::string(CAIRN_SOURCE_DIR) + "/models/cairn-learned.safetensors");
  if (model) {
    auto latent = api::EncodeLatentSubmap(*model, testing::Street(2000, 5), 0.f);
    if (latent) {
      Put(out / "fuzz_latent", "street2000", std::string(1, '\1') + latent->data());
      Put(out / "fuzz_latent", "street2000_raw", std::string(1, '\0') + latent->data());
      v1::QueryPlaceRequest lq;
      *lq.mutable_scan()->mutable_learned_features() = *latent;
      Put(out / "fuzz_requests", "query_latent", std::string(1, '\0') + lq.SerializeAsString());
    }
  }
  // A minimal safetensors file: one F32 tensor and metadata.
  const std::string header = R"({"__metadata__":{"format":"pt"},"w":{"dtype":"F32","shape":[2],"data_offsets":[0,8]}})";
  std::string st(8, '\0');
  for (int i = 0; i < 8; ++i) st[i] = static_cast<char>((header.size() >> (8 * i)) & 0xff);
  st += header + std::string(8, '\0');
  Put(out / "fuzz_safetensors", "tiny", st);

  const fs::path tmp = fs::temp_directory_path() / "cairn-seeds";
  fs::create_directories(tmp);
  const PointCloud small = testing::Street(40, 6);
  (void)WritePly((tmp / "a.ply").string(), small);
  (void)WritePcd((tmp / "a.pcd").string(), small);
  (void)WriteKittiBin((tmp / "a.bin").string(), small);
  (void)WriteKittiPoses((tmp / "poses.txt").string(), {testing::At(0, 0, 0), testing::At(1, 2, 0, 0.3)});
  Put(out / "fuzz_cloud_files", "ply", std::string(1, '\0') + Slurp(tmp / "a.ply"));
  Put(out / "fuzz_cloud_files", "pcd", std::string(1, '\1') + Slurp(tmp / "a.pcd"));
  Put(out / "fuzz_cloud_files", "kitti_bin", std::string(1, '\2') + Slurp(tmp / "a.bin"));
  Put(out / "fuzz_cloud_files", "kitti_poses", std::string(1, '\3') + Slurp(tmp / "poses.txt"));
  fs::remove_all(tmp);

  v1::QueryPlaceRequest q;
  *q.mutable_scan()->mutable_cloud() = api::RawCloud(small);
  Put(out / "fuzz_requests", "query_raw", std::string(1, '\0') + q.SerializeAsString());
  v1::LocalizeRequest l;
  *l.mutable_scan()->mutable_cloud()->mutable_draco()->mutable_blob() = EncodeDraco(small).value();
  Put(out / "fuzz_requests", "localize_draco", std::string(1, '\1') + l.SerializeAsString());
  v1::IngestSubmapsRequest ing;
  *ing.add_submaps() = testing::WireSubmap("s/0", "s", small, testing::At(5, 5, 0));
  Put(out / "fuzz_requests", "ingest", std::string(1, '\2') + ing.SerializeAsString());
  v1::IngestScansRequest scans;
  scans.set_session_id("s");
  *scans.mutable_pose() = api::FromPose(testing::At(1, 1, 0));
  *scans.mutable_cloud() = api::RawCloud(small);
  Put(out / "fuzz_requests", "ingest_scans", std::string(1, '\3') + scans.SerializeAsString());
  v1::GetSubmapsRequest g;
  g.add_ids("s/0");
  g.add_ids("a/b/c");
  Put(out / "fuzz_requests", "get_submaps", std::string(1, '\4') + g.SerializeAsString());
  v1::GetRegionRequest r;
  r.mutable_circle()->set_radius_m(50);
  r.add_held_ids("s/0");
  Put(out / "fuzz_requests", "get_region", std::string(1, '\5') + r.SerializeAsString());

  // fuzz_handlers: byte 0 is the RPC (fuzz_handlers.cpp's order); the
  // names match the sessions its map starts with ("seed" committed, "open").
  const fs::path hd = out / "fuzz_handlers";
  auto put = [&](int rpc, const std::string& name, const google::protobuf::Message& m) {
    Put(hd, name, std::string(1, static_cast<char>(rpc)) + m.SerializeAsString());
  };
  v1::CreateSessionRequest cs;
  cs.set_id("new");
  cs.set_sensor("os1-64");
  put(0, "create_session", cs);
  v1::CommitSessionRequest cm;
  cm.set_session_id("open");
  put(1, "commit_session", cm);
  v1::AbortSessionRequest ab;
  ab.set_session_id("open");
  put(2, "abort_session", ab);
  put(3, "list_sessions", v1::ListSessionsRequest());
  v1::DeleteSessionRequest del;
  del.set_session_id("new");
  put(4, "delete_session", del);
  v1::IngestSubmapsRequest into_open;
  *into_open.add_submaps() = testing::WireSubmap("open/0", "open", testing::Street(800, 21), testing::At(10, 3, 0));
  put(5, "ingest_submaps", into_open);
  put(6 + 13, "ingest_submaps_acked_twice", into_open);
  v1::IngestScansRequest sc;
  sc.set_session_id("open");
  *sc.mutable_pose() = api::FromPose(testing::At(2, 1, 0));
  *sc.mutable_cloud() = api::RawCloud(testing::Street(800, 22));
  put(7 + 26, "ingest_scans_thrice", sc);
  v1::QueryPlaceRequest qp;
  *qp.mutable_scan()->mutable_cloud() = api::DracoCloud(testing::Street(1500, 12)).value();
  put(8, "query_place", qp);
  v1::LocalizeRequest lz;
  *lz.mutable_scan()->mutable_cloud() = api::RawCloud(testing::Street(1500, 13));
  lz.mutable_scan()->set_time_ns(5);
  put(9 + 13, "localize_twice", lz);
  v1::GetSubmapsRequest gs;
  gs.add_ids("seed/1");
  gs.add_ids("seed/9");
  put(10, "get_submaps", gs);
  v1::GetRegionRequest gr;
  gr.mutable_circle()->set_radius_m(40);
  gr.add_held_ids("seed/0");
  put(11, "get_region", gr);
  put(12, "get_map_info", v1::GetMapInfoRequest());
  // fuzz_images: byte 0 picks the decoder (fuzz_images.cpp: 0 grey, 1 RGB,
  // 2 header size, 3 16-bit depth PNG, 4 ANF1 blob).
  const fs::path im = out / "fuzz_images";
  Image8 rgb{12, 8, 3, {}};
  for (int i = 0; i < rgb.width * rgb.height * 3; ++i) rgb.pixels.push_back(static_cast<uint8_t>(i * 37 + (i >> 3)));
  Image8 grey{12, 8, 1, {}};
  for (int i = 0; i < grey.width * grey.height; ++i) grey.pixels.push_back(static_cast<uint8_t>(i * 11));
  const std::string png_rgb = EncodePng(rgb).value(), png_grey = EncodePng(grey).value();
  const std::string jpg_rgb = EncodeJpeg(rgb, 90).value(), jpg_grey = EncodeJpeg(grey, 75).value();
  Put(im, "png_rgb_as_grey", std::string(1, '\0') + png_rgb);
  Put(im, "jpeg_rgb_as_grey", std::string(1, '\0') + jpg_rgb);
  Put(im, "png_grey_as_rgb", std::string(1, '\1') + png_grey);
  Put(im, "jpeg_grey_as_rgb", std::string(1, '\1') + jpg_grey);
  Put(im, "jpeg_size", std::string(1, '\2') + jpg_rgb);
  Put(im, "png_size", std::string(1, '\2') + png_rgb);
  std::vector<uint16_t> depth(10 * 6);
  for (size_t i = 0; i < depth.size(); ++i) depth[i] = static_cast<uint16_t>(i % 7 == 0 ? 0 : 500 + 97 * i);
  Put(im, "depth_png16", std::string(1, '\3') + EncodePng16(depth, 10, 6).value());
  AnchoredFeatures anchored;
  for (int i = 0; i < 3; ++i) {
    anchored.points.emplace_back(1.5f * i, -2.f + i, 4.f + 0.25f * i);
    anchored.descriptors.push_back({0x0123456789abcdefull * (i + 1), ~0ull >> i, 0, 0xf0f0f0f0f0f0f0f0ull});
  }
  Put(im, "anf1", std::string(1, '\4') + SerializeAnchoredFeatures(anchored));
  Put(im, "anf1_empty", std::string(1, '\4') + SerializeAnchoredFeatures({}));
  std::printf("make_seeds: corpus in %s\n", out.c_str());
  return 0;
}
