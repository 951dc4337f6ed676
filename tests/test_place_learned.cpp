// The learned path inside the place map: descriptors computed at ingest from
// the compressed latent cloud, recomputed from the stored latent alone (no
// decoding), and never mixed with descriptors of other weights.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>

#include "codec/latent_codec.h"
#include "support/data.h"
#include "io/kitti.h"
#include "localize/localizer.h"
#include "ingest/ingest.h"
#include "map/submap_builder.h"

namespace cairn {
namespace {

const std::string kData = CAIRN_SHARED_DATA;
const std::string kModel = std::string(CAIRN_SOURCE_DIR) + "/models/cairn-learned.safetensors";

bool HaveData() { return std::filesystem::exists(kData + "/kitti08_loop_pair/000720.bin"); }
#define REQUIRE_DATA() CAIRN_NEED_DATA(HaveData(), "../shared/data/kitti08_loop_pair")

struct Fixture {
  PlaceConfig place;
  PointCloud submap;
  SubmapDescriptors blobs;
};

// One submap from the real KITTI scan, as the mapping pipeline builds it.
Result<Fixture> MakeFixture() {
  auto model = LoadLearnedModel(kModel);
  if (!model) return MakeError(model.error() + " (run training/train.py, see README)");
  Fixture f;
  f.place.learned = std::make_shared<const LearnedModel>(std::move(model).value());
  auto scan = ReadKittiBin(kData + "/kitti08_loop_pair/000720.bin");
  if (!scan) return MakeError(scan.error());
  SubmapBuilder b;
  auto built = b.Add(*scan, Pose::Identity(), 0);
  auto rest = b.Finish();
  built.insert(built.end(), rest.begin(), rest.end());
  if (built.size() != 1) return MakeError("expected one submap");
  f.submap = built[0].cloud;
  auto d = ComputeSubmapDescriptors(f.submap, f.place);
  if (!d) return MakeError(d.error());
  f.blobs = std::move(d).value();
  return f;
}

Submap Meta(const std::string& id) {
  Submap m;
  m.id = id;
  m.session_id = "s";
  return m;
}

TEST(PlaceMapLearned, IngestStoresLatentAndDescriptorAndTheMapRecordsTheKind) {
  REQUIRE_DATA();
  auto f = MakeFixture();
  ASSERT_TRUE(f.ok()) << f.error();
  ASSERT_TRUE(f->blobs.local_features.count(kLatentKind));
  ASSERT_TRUE(f->blobs.descriptors.count(kRetrieverKind));
  auto latent = DecodeLatentBlob(f->blobs.local_features.at(kLatentKind));
  ASSERT_TRUE(latent.ok()) << latent.error();
  EXPECT_GT(latent->size(), 500u);
  std::printf("latent: %zu cells, %zu bytes for %zu points (%.2f bits/point)\n", latent->size(),
              f->blobs.local_features.at(kLatentKind).size(), f->submap.size(),
              8.0 * f->blobs.local_features.at(kLatentKind).size() / f->submap.size());
  // The leveling the latent was encoded in is kept beside it, and is what
  // PlaceLeveling recomputes from the geometry (the server's fallback for
  // submaps stored before it was kept).
  ASSERT_TRUE(f->blobs.local_features.count(kLatentLevelingKind));
  auto leveling = DeserializeLeveling(f->blobs.local_features.at(kLatentLevelingKind));
  ASSERT_TRUE(leveling.ok()) << leveling.error();
  EXPECT_LT((*leveling * leveling->transpose() - Eigen::Matrix3f::Identity()).norm(), 1e-5);
  EXPECT_LT((*leveling - PlaceLeveling(f->submap, f->place)).norm(), 1e-6);
  EXPECT_FALSE(DeserializeLeveling(f->blobs.local_features.at(kLatentLevelingKind).substr(0, 30)).ok());
  PlaceMap map(f->place);
  ASSERT_TRUE(map.Add(Meta("a"), f->blobs.descriptors, f->blobs.local_features).ok());
  EXPECT_EQ(map.retriever_index().size(), 1u);
  EXPECT_EQ(map.descriptor_kinds(), (std::vector<std::string>{kScanContextKind, kRetrieverKind}));
}

TEST(PlaceMapLearned, DescriptorFromTheStoredLatentAloneEqualsTheIngestedOne) {
  REQUIRE_DATA();
  auto f = MakeFixture();
  ASSERT_TRUE(f.ok()) << f.error();
  auto stored = DeserializeDescriptorVector(f->blobs.descriptors.at(kRetrieverKind));
  ASSERT_TRUE(stored.ok()) << stored.error();
  auto without = f->blobs.descriptors;
  without.erase(kRetrieverKind);  // only the compressed features are left
  PlaceMap map(f->place);
  ASSERT_TRUE(map.Add(Meta("a"), without, f->blobs.local_features).ok());
  ASSERT_EQ(map.submap(0).retriever.size(), stored->v.size());
  EXPECT_LT((map.submap(0).retriever - stored->v).cwiseAbs().maxCoeff(), 1e-6f);
}

TEST(PlaceMapLearned, TheReferenceScanIsDescribedAsAQueryScanWouldBe) {
  // A submap built from scans also stores the Retriever descriptor of its
  // reference scan, prepared as the server prepares a query scan: the same
  // scan sent as a query gives that very descriptor at the yaw hypothesis 0.
  REQUIRE_DATA();
  auto model = LoadLearnedModel(kModel);
  ASSERT_TRUE(model.ok()) << model.error();
  PlaceConfig place;
  place.learned = std::make_shared<const LearnedModel>(std::move(model).value());
  auto scan = ReadKittiBin(kData + "/kitti08_loop_pair/000720.bin");
  ASSERT_TRUE(scan.ok()) << scan.error();
  SubmapBuilder b;
  auto built = b.Add(*scan, Pose::Identity(), 0);
  auto rest = b.Finish();
  built.insert(built.end(), rest.begin(), rest.end());
  ASSERT_EQ(built.size(), 1u);
  ASSERT_GT(built[0].reference_scan.size(), 1000u);
  for (const auto& p : built[0].reference_scan.xyz) {
    EXPECT_GE(p.norm(), SubmapBuilderConfig{}.min_range_m - 1e-3f);
    EXPECT_LE(p.head<2>().norm(), SubmapBuilderConfig{}.crop_radius_m + 1e-3f);
  }
  auto d = ComputeSubmapDescriptors(built[0].cloud, place, 0.0, &built[0].reference_scan);
  ASSERT_TRUE(d.ok()) << d.error();
  ASSERT_TRUE(d->descriptors.count(kRetrieverScanKind));
  auto stored = DeserializeDescriptorVector(d->descriptors.at(kRetrieverScanKind));
  ASSERT_TRUE(stored.ok()) << stored.error();
  auto q = ComputeQueryFeatures(*scan, place, /*with_local_features=*/false, /*with_retriever=*/true);
  ASSERT_TRUE(q.ok()) << q.error();
  ASSERT_FALSE(q->retriever.empty());
  // (The builder voxels each scan and then the submap: a few 1e-5 apart.)
  EXPECT_LT((q->retriever[0] - stored->v).cwiseAbs().maxCoeff(), 1e-4f);
  // The ingest path (cairn-map build, the server's IngestScans) stores the same.
  auto record = MakeSubmapRecord(built[0], "s", DracoEncodeConfig{}, &place);
  ASSERT_TRUE(record.ok()) << record.error();
  ASSERT_TRUE(record->descriptors.count(kRetrieverScanKind));
  EXPECT_EQ(record->descriptors.at(kRetrieverScanKind), d->descriptors.at(kRetrieverScanKind));
  // Without a reference scan (IngestSubmaps of client-built submaps) there is none.
  auto plain = ComputeSubmapDescriptors(built[0].cloud, place, 0.0);
  ASSERT_TRUE(plain.ok()) << plain.error();
  EXPECT_FALSE(plain->descriptors.count(kRetrieverScanKind));

  // The map indexes it beside the submap's own, and a query's Retriever
  // distance to the submap is the smaller of the two: here the submap's own
  // is of another place (the scan mirrored), its reference scan's of the query.
  PointCloud mirrored = built[0].cloud;
  for (auto& p : mirrored.xyz) p.y() = -p.y();
  auto other = ComputeSubmapDescriptors(mirrored, place, 0.0);
  ASSERT_TRUE(other.ok()) << other.error();
  other->descriptors[kRetrieverScanKind] = d->descriptors.at(kRetrieverScanKind);
  PlaceMap map(place);
  ASSERT_TRUE(map.Add(Meta("a"), other->descriptors, other->local_features).ok());
  EXPECT_EQ(map.retriever_scan_index().size(), 1u);
  EXPECT_EQ(map.descriptor_kinds(), (std::vector<std::string>{kScanContextKind, kRetrieverKind, kRetrieverScanKind}));
  PlaceQuery pq;
  pq.scan = *scan;
  pq.options.descriptor = DescriptorKind::kRetriever;
  auto r = Localize(map, pq);
  ASSERT_TRUE(r.ok()) << r.error();
  ASSERT_FALSE(r->candidates.empty());
  const float to_submap = (q->retriever[0] - map.submap(0).retriever).norm();
  std::printf("query to the submap's descriptor %.4f, to its reference scan's %.6f; candidate %.6f\n", to_submap,
              (q->retriever[0] - stored->v).norm(), r->candidates[0].retriever_distance);
  EXPECT_LT(r->candidates[0].retriever_distance, 1e-3f);
  EXPECT_GT(to_submap, 0.1f);
}

Eigen::VectorXf StoredRetriever(const SubmapDescriptors& d) {
  return DeserializeDescriptorVector(d.descriptors.at(kRetrieverKind)).value().v;
}

TEST(PlaceMapLearned, SubmapsAreDescribedInTheirTravelFrame) {
  // The same place mapped by a sensor mounted 47 degrees to the left (as
  // Boreas'): its points lie turned by -47 degrees and travel shows at
  // -47 degrees. Described in the travel frame, it looks like the forward
  // sensor's submap to the Retriever; described as it lies, it does not.
  REQUIRE_DATA();
  auto f = MakeFixture();
  ASSERT_TRUE(f.ok()) << f.error();
  const double mount = 0.82;
  const Eigen::Matrix3f turn = Eigen::AngleAxisf(-mount, Eigen::Vector3f::UnitZ()).toRotationMatrix();
  PointCloud mounted = f->submap;
  for (auto& p : mounted.xyz) p = turn * p;
  auto travel = ComputeSubmapDescriptors(mounted, f->place, -mount);
  auto as_lies = ComputeSubmapDescriptors(mounted, f->place, 0.0);
  ASSERT_TRUE(travel.ok() && as_lies.ok());
  const Eigen::VectorXf forward = StoredRetriever(f->blobs);
  const float d_travel = (StoredRetriever(*travel) - forward).norm();
  const float d_as_lies = (StoredRetriever(*as_lies) - forward).norm();
  std::printf("descriptor distance to the forward sensor's submap: %.3f in the travel frame, %.3f as it lies\n",
              d_travel, d_as_lies);
  EXPECT_LT(d_travel, 0.5f * d_as_lies);
  // Scan Context stays in the submap frame (its yaw seeds registration).
  EXPECT_EQ(travel->descriptors.at(kScanContextKind), as_lies->descriptors.at(kScanContextKind));
  // The stored latent carries the yaw, so the map re-describes it alike.
  auto latent = DecodeLatentBlob(travel->local_features.at(kLatentKind));
  ASSERT_TRUE(latent.ok()) << latent.error();
  EXPECT_NEAR(latent->travel_yaw_rad, -mount, 1e-6);
  auto without = travel->descriptors;
  without.erase(kRetrieverKind);
  PlaceMap map(f->place);
  ASSERT_TRUE(map.Add(Meta("a"), without, travel->local_features).ok());
  EXPECT_LT((map.submap(0).retriever - StoredRetriever(*travel)).cwiseAbs().maxCoeff(), 1e-6f);
  EXPECT_FALSE(ComputeSubmapDescriptors(mounted, f->place, std::nan("")).ok());
}

TEST(PlaceMapLearned, DescriptorsOfOtherWeightsAreNeverSearched) {
  REQUIRE_DATA();
  auto f = MakeFixture();
  ASSERT_TRUE(f.ok()) << f.error();
  auto d = DeserializeDescriptorVector(f->blobs.descriptors.at(kRetrieverKind));
  ASSERT_TRUE(d.ok());
  EXPECT_EQ(d->model, f->place.learned->fingerprint);
  d->model ^= 1u;  // as if ingested with other weights
  auto other = f->blobs.descriptors;
  other[kRetrieverKind] = SerializeDescriptorVector(*d);
  PlaceMap map(f->place);
  ASSERT_TRUE(map.Add(Meta("a"), other, f->blobs.local_features).ok());
  EXPECT_EQ(map.retriever_index().size(), 0u);
  EXPECT_EQ(map.stale_learned(), 1u);
  EXPECT_EQ(map.descriptor_kinds(), std::vector<std::string>{kScanContextKind});
  // A Retriever query on it says why instead of answering from nothing.
  PlaceQuery q;
  auto scan = ReadKittiBin(kData + "/kitti08_loop_pair/001500.bin");
  ASSERT_TRUE(scan.ok());
  q.scan = *scan;
  q.options.descriptor = DescriptorKind::kRetriever;
  auto r = Localize(map, q);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("Retriever descriptors"), std::string::npos) << r.error();
}

TEST(PlaceMapLearned, LatentsOfOtherWeightsAreNeverDescribed) {
  REQUIRE_DATA();
  auto f = MakeFixture();
  ASSERT_TRUE(f.ok()) << f.error();
  auto latent = DecodeLatentBlob(f->blobs.local_features.at(kLatentKind));
  ASSERT_TRUE(latent.ok()) << latent.error();
  EXPECT_EQ(latent->model, f->place.learned->fingerprint);
  latent->model ^= 1u;  // codes from other weights, and no descriptor blob to go by
  auto descriptors = f->blobs.descriptors;
  descriptors.erase(kRetrieverKind);
  auto features = f->blobs.local_features;
  features[kLatentKind] = EncodeLatentBlob(*latent).value();
  PlaceMap map(f->place);
  ASSERT_TRUE(map.Add(Meta("a"), descriptors, features).ok());
  EXPECT_EQ(map.retriever_index().size(), 0u);
  EXPECT_EQ(map.stale_learned(), 1u);
  // A query sent as those codes is refused before anything decodes them.
  PlaceQuery q;
  q.latent = LatentQuery{*latent};
  auto r = Localize(map, q);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("other weights"), std::string::npos) << r.error();
}

TEST(PlaceMapLearned, CorruptDescriptorBlobIsAnError) {
  EXPECT_FALSE(DeserializeDescriptorVector("GDV1").ok());
  DescriptorVector d{Eigen::VectorXf::Ones(4), 7};
  std::string b = SerializeDescriptorVector(d);
  EXPECT_TRUE(DeserializeDescriptorVector(b).ok());
  EXPECT_FALSE(DeserializeDescriptorVector(b.substr(0, b.size() - 1)).ok());
}

}  // namespace
}  // namespace cairn
