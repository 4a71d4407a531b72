// Distribution behind one small interface (Arbor's distributed_context): the
// engine exchanges spikes, commands and counters through a
// DistributedContext and never calls MPI itself. Implementations:
//
//   LocalContext   one process, rank 0 of 1 (the default; every call is a
//                  copy or a no-op);
//   MpiContext     Open MPI ranks (mpi_context.h, only in builds configured
//                  with MPI: SDDPG_HAVE_MPI);
//
// Every rank calls the collectives in the same order with the same sizes
// where the comment says so; the engine guarantees that. Failures inside
// MPI end the whole job (Open MPI's MPI_ERRORS_ARE_FATAL): a run either
// finishes on every rank or on none, which is what lets rank 0 write its
// outputs only after success.
#ifndef SDDPG_RUNTIME_DISTRIBUTED_CONTEXT_H_
#define SDDPG_RUNTIME_DISTRIBUTED_CONTEXT_H_

#include <cstdint>
#include <memory>
#include <span>
#include <string>

namespace sddpg::runtime {

class DistributedContext {
 public:
  virtual ~DistributedContext() = default;

  virtual int rank() const = 0;
  virtual int size() const = 0;
  // "local" or "mpi", for reports.
  virtual std::string name() const = 0;
  // data (the same size on every rank) from rank 0 to all ranks.
  virtual void Broadcast(std::span<std::uint32_t> data) = 0;
  // recv[r] = what rank r passed as send[rank()] (one entry per rank).
  virtual void AllToAll(std::span<const std::uint32_t> send, std::span<std::uint32_t> recv) = 0;
  // Rank r's send[send_offset[q] .. + send_count[q]) arrives in rank q's
  // recv[recv_offset[r] .. + recv_count[r]).
  virtual void AllToAllV(std::span<const std::uint32_t> send, std::span<const int> send_count,
                         std::span<const int> send_offset, std::span<std::uint32_t> recv,
                         std::span<const int> recv_count, std::span<const int> recv_offset) = 0;
  // Rank 0 receives every rank's send (count[r] entries at offset[r]; count
  // and offset are only read on rank 0; recv may be empty elsewhere).
  virtual void Gather(std::span<const std::uint32_t> send, std::span<std::uint32_t> recv,
                      std::span<const int> count, std::span<const int> offset) = 0;
  virtual void Gather64(std::span<const std::uint64_t> send, std::span<std::uint64_t> recv,
                        std::span<const int> count, std::span<const int> offset) = 0;
};

// Rank 0 of 1.
std::shared_ptr<DistributedContext> MakeLocalContext();

}  // namespace sddpg::runtime

#endif  // SDDPG_RUNTIME_DISTRIBUTED_CONTEXT_H_
