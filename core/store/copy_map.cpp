#include "store/copy_map.h"

#include <vector>

namespace cairn {

Result<CopyReport> CopyMap(MapStore& from, MapStore& to, const CopyMapConfig& config,
                           const std::function<void(size_t, size_t)>& progress) {
  if (to.read_only()) return MakeError("CopyMap: the target store is read-only (a hot standby); copy to the primary");
  if (config.batch_submaps == 0) return MakeError("CopyMap: batch_submaps must be at least 1");
  auto sessions = from.ListSessions();
  if (!sessions) return Error{"CopyMap: listing the source's sessions: " + sessions.error(), sessions.retryable()};
  CopyReport report;
  struct Plan {
    Session session;
    std::vector<std::string> ids;
  };
  std::vector<Plan> plans;
  size_t total = 0;
  for (const Session& s : *sessions) {
    if (s.state != SessionState::kCommitted) {
      ++report.sessions_open_skipped;
      continue;
    }
    SubmapFilter f;
    f.session_id = s.id;
    auto listed = from.ListSubmaps(f);
    if (!listed) return MakeError("CopyMap: listing session '" + s.id + "': " + listed.error());
    Plan p{s, {}};
    for (const Submap& m : *listed) p.ids.push_back(m.id);
    total += p.ids.size();
    plans.push_back(std::move(p));
  }
  size_t done = 0;
  for (const Plan& p : plans) {
    auto existing = to.GetSession(p.session.id);
    if (existing && existing->state == SessionState::kCommitted) {
      SubmapFilter f;
      f.session_id = p.session.id;
      auto there = to.ListSubmaps(f);
      if (!there) return MakeError("CopyMap: checking session '" + p.session.id + "' in the target: " + there.error());
      if (there->size() != p.ids.size())
        return MakeError("CopyMap: session '" + p.session.id + "' is committed in the target with " +
                         std::to_string(there->size()) + " submaps, the source has " + std::to_string(p.ids.size()) +
                         "; these are different maps: copy into an empty store");
      ++report.sessions_already_there;
      report.submaps_already_there += p.ids.size();
      done += p.ids.size();
      if (progress) progress(done, total);
      continue;
    }
    Session create = p.session;
    create.state = SessionState::kOpen;
    if (auto c = to.CreateSession(create); !c)
      return MakeError("CopyMap: creating session '" + p.session.id + "' in the target: " + c.error());
    std::vector<SubmapRecord> batch;
    auto flush = [&]() -> Status {
      if (batch.empty()) return Status::Ok();
      auto put = to.PutSubmaps(batch);
      if (!put) return MakeError("CopyMap: writing session '" + p.session.id + "': " + put.error());
      for (PutOutcome o : *put) ++(o == PutOutcome::kStored ? report.submaps_copied : report.submaps_already_there);
      done += batch.size();
      batch.clear();
      if (progress) progress(done, total);
      return Status::Ok();
    };
    for (const std::string& id : p.ids) {
      auto rec = from.GetSubmap(id);
      if (!rec) return MakeError("CopyMap: reading submap '" + id + "': " + rec.error());
      report.bytes += rec->geometry.size();
      for (const auto& [k, v] : rec->descriptors) report.bytes += v.size();
      for (const auto& [k, v] : rec->local_features) report.bytes += v.size();
      batch.push_back(std::move(rec).value());
      if (batch.size() >= config.batch_submaps)
        if (auto st = flush(); !st) return MakeError(st.error());
    }
    if (auto st = flush(); !st) return MakeError(st.error());
    if (auto st = to.CommitSession(p.session.id); !st)
      return MakeError("CopyMap: committing session '" + p.session.id + "' in the target: " + st.error());
    ++report.sessions_copied;
  }
  return report;
}

}  // namespace cairn
