#include "thread_team.h"

#include <utility>

namespace sddpg::runtime {

ThreadTeam::ThreadTeam(std::uint32_t size, std::function<void(std::uint32_t)> work)
    : work_(std::move(work)),
      start_(static_cast<std::ptrdiff_t>(size)),
      done_(static_cast<std::ptrdiff_t>(size)) {
  threads_.reserve(size - 1);
  for (std::uint32_t m = 1; m < size; ++m) threads_.emplace_back([this, m] { Loop(m); });
}

ThreadTeam::~ThreadTeam() {
  stop_.store(true, std::memory_order_relaxed);
  start_.arrive_and_wait();  // the barrier orders the store before the members' load
  for (std::thread& t : threads_) t.join();
}

void ThreadTeam::Run() {
  start_.arrive_and_wait();
  work_(0);
  done_.arrive_and_wait();
}

void ThreadTeam::Loop(std::uint32_t member) {
  for (;;) {
    start_.arrive_and_wait();
    if (stop_.load(std::memory_order_relaxed)) return;
    work_(member);
    done_.arrive_and_wait();
  }
}

}  // namespace sddpg::runtime
