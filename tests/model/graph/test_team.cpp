// The thread team (model/graph/team.h): its barrier orders every thread's writes, its
// waits sleep once the spin runs out and are woken, and it runs nothing twice.
#include <atomic>
#include <chrono>
#include <stdexcept>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "model/graph/team.h"

namespace imutext::team {
namespace {

// Each round every thread writes its slot (plain ints), waits at the barrier, reads
// every other thread's slot, waits again: a barrier that let a thread through early
// shows as a stale slot (and as a race under TSan, tools/sanitize.sh).
struct Rounds {
  Team* team;
  int rounds;
  std::vector<int> slot;
  std::atomic<int> stale{0}, calls{0};
};

void rounds_job(void* c, int tid) {
  Rounds& r = *static_cast<Rounds*>(c);
  const int nt = r.team->active();
  r.calls.fetch_add(1);
  for (int k = 0; k < r.rounds; ++k) {
    r.slot[tid] = k * nt + tid;
    r.team->barrier();
    for (int t = 0; t < nt; ++t)
      if (r.slot[t] != k * nt + t) r.stale.fetch_add(1);
    r.team->barrier();
  }
}

int run_rounds(Team& team, int rounds) {
  Rounds r{&team, rounds, std::vector<int>(team.threads(), -1)};
  team.run(rounds_job, &r);
  EXPECT_EQ(r.calls.load(), team.active()) << "every thread runs the job exactly once";
  return r.stale.load();
}

TEST(Team, BarrierOrdersEveryThreadsWrites) {
  for (int nt : {1, 2, 3, 4})
    for (int spin : {kDefaultSpinUs, 0}) {  // 0: every wait that finds nothing sleeps
      Team team(nt, spin, false);           // not adapting: every run on all threads
      for (int run = 0; run < 4; ++run) EXPECT_EQ(run_rounds(team, 50), 0) << nt << " threads, spin " << spin;
    }
}

TEST(Team, WaitsSleepWhenTheSpinRunsOutAndAreWoken) {
  Team team(2, 0, false);
  EXPECT_EQ(run_rounds(team, 100), 0);
  // With no spin, the worker sleeps between runs at least: it went to sleep and was
  // woken by the next run (else the second run would hang or miss the worker).
  std::this_thread::sleep_for(std::chrono::milliseconds(5));
  EXPECT_EQ(run_rounds(team, 100), 0);
  EXPECT_GE(team.sleeps(), 1u);
}

TEST(Team, WorkerAsleepAfterIdleRunsTheNextJob) {
  Team team(2, 50, false);
  EXPECT_EQ(run_rounds(team, 10), 0);
  const uint64_t before = team.sleeps();
  std::this_thread::sleep_for(std::chrono::milliseconds(20));  // ≫ 50 µs: the worker sleeps
  EXPECT_EQ(run_rounds(team, 10), 0);
  EXPECT_GT(team.sleeps(), before);
}

// Adapting, the team runs alone when that is faster and whole when that is: here the
// job itself makes one mode slow (5 ms of sleep on thread 0 in it: more than a busy
// machine's scheduling delays, which may make a single run of the other mode slow too).
struct Slow {
  Team* team;
  int slow_when;  // active() at which the job sleeps
  int solo = 0;
};
void slow_job(void* c, int tid) {
  Slow& s = *static_cast<Slow*>(c);
  if (tid != 0) return;
  s.solo += s.team->active() == 1;
  if (s.team->active() == s.slow_when) std::this_thread::sleep_for(std::chrono::milliseconds(5));
}

TEST(Team, AdaptingRunsTheFasterMode) {
  Team whole_slow(2, 100, true), alone_slow(2, 100, true), fixed(2, 100, false);
  Slow a{&whole_slow, 2}, b{&alone_slow, 1}, c{&fixed, 1};
  for (int r = 0; r < 300; ++r) whole_slow.run(slow_job, &a), alone_slow.run(slow_job, &b), fixed.run(slow_job, &c);
  EXPECT_GE(a.solo, 280) << "whole is slow: alone but for the first 15 runs and the probe at run 256";
  EXPECT_LE(b.solo, 10) << "alone is slow: the probes (and a few runs after a probe a busy machine slowed)";
  EXPECT_EQ(c.solo, 0) << "not adapting: always whole";
  EXPECT_EQ(whole_slow.solo_runs(), static_cast<uint64_t>(a.solo));
}

// Two threads fast but every third run 5 ms late (what another process holding a core
// does to a window), one thread a steady 1 ms: the median prefers two threads, the tail
// (and p99) one. The team must run alone: a tail triggers a probe, which wins on the
// mean, and trials of two threads end at their first late run. The median rule this
// replaced kept two threads for all 300 runs (solo = the 2 probes).
struct Tail {
  Team* team;
  int runs_whole = 0, solo = 0;
};
void tail_job(void* c, int tid) {
  Tail& s = *static_cast<Tail*>(c);
  if (tid != 0) return;
  if (s.team->active() == 1) {
    ++s.solo;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  } else if (++s.runs_whole % 3 == 0) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
}

TEST(Team, AdaptingAvoidsAModeWithATail) {
  Team team(2, 100, true);
  Tail t{&team};
  for (int r = 0; r < 300; ++r) team.run(tail_job, &t);
  EXPECT_GE(t.solo, 250) << "two threads' every third run is 5 ms late: alone after the first tail";
  EXPECT_LE(t.runs_whole, 50) << "whole runs: the first 8–16 and short trials after probes";
}

TEST(Team, OneThreadRunsOnTheCaller) {
  Team team(1);
  struct Ctx {
    std::thread::id id;
    int tid = -1, calls = 0;
  } c;
  team.run(
      [](void* p, int tid) {
        Ctx& c = *static_cast<Ctx*>(p);
        c.id = std::this_thread::get_id(), c.tid = tid, ++c.calls;
      },
      &c);
  EXPECT_EQ(c.id, std::this_thread::get_id());
  EXPECT_EQ(c.tid, 0);
  EXPECT_EQ(c.calls, 1);
  EXPECT_EQ(team.sleeps(), 0u);
}

TEST(Team, RejectsBadArguments) {
  EXPECT_THROW(Team(0), std::invalid_argument);
  EXPECT_THROW(Team(2, -1), std::invalid_argument);
}

TEST(Team, ShareCoversEveryItemOnce) {
  for (int n : {0, 1, 5, 80, 481})
    for (int nt : {1, 2, 3, 7}) {
      int next = 0;
      for (int t = 0; t < nt; ++t) {
        const Range r = share(n, t, nt);
        EXPECT_EQ(r.b, next) << n << " items, " << nt << " threads";
        EXPECT_LE(r.e - r.b, n / nt + 1);
        next = r.e;
      }
      EXPECT_EQ(next, n);
    }
}

}  // namespace
}  // namespace imutext::team
