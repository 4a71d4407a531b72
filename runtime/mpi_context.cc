#include "sddpg/runtime/mpi_context.h"

#include <mpi.h>

#include <cstdint>
#include <cstdlib>
#include <string>

namespace sddpg::runtime {
namespace {

// Counts and offsets are int in MPI; the engine checked they fit.
class MpiContext final : public DistributedContext {
 public:
  MpiContext() {
    MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
    MPI_Comm_size(MPI_COMM_WORLD, &size_);
  }
  int rank() const override { return rank_; }
  int size() const override { return size_; }
  std::string name() const override { return "mpi"; }

  void Broadcast(std::span<std::uint32_t> data) override {
    MPI_Bcast(data.data(), static_cast<int>(data.size()), MPI_UINT32_T, 0, MPI_COMM_WORLD);
  }
  void AllToAll(std::span<const std::uint32_t> send, std::span<std::uint32_t> recv) override {
    MPI_Alltoall(send.data(), 1, MPI_UINT32_T, recv.data(), 1, MPI_UINT32_T, MPI_COMM_WORLD);
  }
  void AllToAllV(std::span<const std::uint32_t> send, std::span<const int> send_count,
                 std::span<const int> send_offset, std::span<std::uint32_t> recv,
                 std::span<const int> recv_count, std::span<const int> recv_offset) override {
    MPI_Alltoallv(send.data(), send_count.data(), send_offset.data(), MPI_UINT32_T, recv.data(),
                  recv_count.data(), recv_offset.data(), MPI_UINT32_T, MPI_COMM_WORLD);
  }
  void Gather(std::span<const std::uint32_t> send, std::span<std::uint32_t> recv,
              std::span<const int> count, std::span<const int> offset) override {
    MPI_Gatherv(send.data(), static_cast<int>(send.size()), MPI_UINT32_T, recv.data(), count.data(),
                offset.data(), MPI_UINT32_T, 0, MPI_COMM_WORLD);
  }
  void Gather64(std::span<const std::uint64_t> send, std::span<std::uint64_t> recv,
                std::span<const int> count, std::span<const int> offset) override {
    MPI_Gatherv(send.data(), static_cast<int>(send.size()), MPI_UINT64_T, recv.data(), count.data(),
                offset.data(), MPI_UINT64_T, 0, MPI_COMM_WORLD);
  }

 private:
  int rank_ = 0;
  int size_ = 1;
};

bool g_initialised = false;

}  // namespace

bool LaunchedByMpiLauncher() {
  return std::getenv("OMPI_COMM_WORLD_SIZE") != nullptr || std::getenv("PMIX_RANK") != nullptr;
}

StatusOr<std::shared_ptr<DistributedContext>> InitMpiContext(int* argc, char*** argv) {
  if (!g_initialised) {
    if (MPI_Init(argc, argv) != MPI_SUCCESS) return InternalError("MPI_Init failed");
    g_initialised = true;
  }
  return std::shared_ptr<DistributedContext>(std::make_shared<MpiContext>());
}

void FinalizeMpi() {
  if (g_initialised) MPI_Finalize();
  g_initialised = false;
}

void AbortMpi(int code) {
  MPI_Abort(MPI_COMM_WORLD, code);
  std::_Exit(code);  // MPI_Abort does not return; this keeps [[noreturn]] true
}

}  // namespace sddpg::runtime
