// The MPI implementation of DistributedContext (Open MPI), in the separate
// library sddpg_loihi::runtime_mpi that only builds configured with MPI
// (CMake finds it: SDDPG_HAVE_MPI). The header names no MPI type, so code
// that includes it compiles without mpi.h.
#ifndef SDDPG_RUNTIME_MPI_CONTEXT_H_
#define SDDPG_RUNTIME_MPI_CONTEXT_H_

#include <memory>

#include "sddpg/base/status.h"
#include "sddpg/runtime/distributed_context.h"

namespace sddpg::runtime {

// True when this process was started by mpirun / mpiexec (Open MPI's
// launcher sets OMPI_COMM_WORLD_SIZE, PMIx sets PMIX_RANK). A plain start
// then never initialises MPI.
bool LaunchedByMpiLauncher();

// MPI_Init (once per process) and a context over MPI_COMM_WORLD. Collective
// failures are fatal to the whole job (MPI_ERRORS_ARE_FATAL), so every rank
// ends together.
StatusOr<std::shared_ptr<DistributedContext>> InitMpiContext(int* argc, char*** argv);
// MPI_Finalize, if InitMpiContext ran.
void FinalizeMpi();
// MPI_Abort(MPI_COMM_WORLD, code): ends every rank.
[[noreturn]] void AbortMpi(int code);

}  // namespace sddpg::runtime

#endif  // SDDPG_RUNTIME_MPI_CONTEXT_H_
