//! Whether this process is one rank of an MPI job, from the launcher's environment (before
//! MPI starts, so that a command can choose its path without initialising MPI).

/// Environment variables by which launchers tell a process it is one rank of a job: Open MPI
/// (`mpirun`), PMIx (`srun --mpi=pmix`, Open MPI 5), PMI-1/2 (MPICH's Hydra, `srun
/// --mpi=pmi2`).
const RANK_VARIABLES: [&str; 3] = ["OMPI_COMM_WORLD_RANK", "PMIX_RANK", "PMI_RANK"];

/// Whether this process was started by an MPI launcher (then `render` runs distributed).
pub fn launched() -> bool {
    launched_rank().is_some()
}

/// This process's rank as the launcher's environment gives it, before MPI starts.
pub fn launched_rank() -> Option<usize> {
    RANK_VARIABLES
        .iter()
        .find_map(|v| std::env::var(v).ok().and_then(|s| s.trim().parse().ok()))
}

/// The job's rank count as the launcher's environment gives it (Open MPI, MPICH's Hydra,
/// Slurm), before MPI starts.
pub fn launched_size() -> Option<usize> {
    ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "SLURM_NTASKS"]
        .iter()
        .find_map(|v| std::env::var(v).ok().and_then(|s| s.trim().parse().ok()))
}
