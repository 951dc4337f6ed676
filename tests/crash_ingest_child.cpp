// Child process of the crash test: ingests a session batch by batch into a
// store (SQLite or PostgreSQL) and prints "ACK first last" after each acknowledged batch. The
// parent SIGKILLs it at random moments.
#include <cstdio>
#include <cstdlib>
#include <string>

#include "store_fixture.h"

int main(int argc, char** argv) {
  if (argc < 6) {
    std::fprintf(stderr, "usage: %s STORE PG_SCHEMA SESSION COUNT BATCH [commit]\n", argv[0]);
    return 2;
  }
  const std::string session = argv[3];
  const int count = std::atoi(argv[4]), batch = std::atoi(argv[5]);
  const bool commit = argc > 6 && std::string(argv[6]) == "commit";
  auto store = cairn::OpenStore({argv[1], argv[2]});
  if (!store) {
    std::fprintf(stderr, "%s\n", store.error().c_str());
    return 1;
  }
  auto s = (*store)->CreateSession({session, "crash test", "sim"});
  if (!s) {
    std::fprintf(stderr, "%s\n", s.error().c_str());
    return 1;
  }
  for (int first = 0; first < count; first += batch) {
    std::vector<cairn::SubmapRecord> records;
    for (int i = first; i < std::min(count, first + batch); ++i)
      records.push_back(cairn::test::MakeRecord(session, i, 6000));
    auto put = (*store)->PutSubmaps(records);
    if (!put) {
      std::fprintf(stderr, "%s\n", put.error().c_str());
      return 1;
    }
    std::printf("ACK %d %d\n", first, first + static_cast<int>(records.size()) - 1);
    std::fflush(stdout);
  }
  if (commit) {
    if (auto st = (*store)->CommitSession(session); !st) {
      std::fprintf(stderr, "%s\n", st.error().c_str());
      return 1;
    }
    std::printf("COMMITTED\n");
    std::fflush(stdout);
  }
  return 0;
}
