// A fixed team of threads that runs one function per member and waits for
// all of them, once per engine step (internal to the runtime library). The
// caller's thread is member 0, so a team of n starts n - 1 threads, once, at
// Create; a Run neither allocates nor creates a thread. Members meet at two
// barriers per Run (start, done); std::barrier spins briefly, then sleeps
// in the kernel, which suits a machine shared with other work.
#ifndef SDDPG_RUNTIME_THREAD_TEAM_H_
#define SDDPG_RUNTIME_THREAD_TEAM_H_

#include <atomic>
#include <barrier>
#include <cstdint>
#include <functional>
#include <thread>
#include <vector>

namespace sddpg::runtime {

class ThreadTeam {
 public:
  // work(member) is called with member = 0 .. size - 1 on every Run.
  ThreadTeam(std::uint32_t size, std::function<void(std::uint32_t)> work);
  ~ThreadTeam();
  ThreadTeam(const ThreadTeam&) = delete;
  ThreadTeam& operator=(const ThreadTeam&) = delete;

  // Runs work(0) here and work(1..size-1) on the team; returns when all have
  // returned (their writes are then visible to the caller).
  void Run();

 private:
  void Loop(std::uint32_t member);

  std::function<void(std::uint32_t)> work_;
  std::barrier<> start_;
  std::barrier<> done_;
  std::atomic<bool> stop_{false};
  std::vector<std::thread> threads_;
};

}  // namespace sddpg::runtime

#endif  // SDDPG_RUNTIME_THREAD_TEAM_H_
