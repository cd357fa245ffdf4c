//! The one aeroloop binary: every command and every node process.

/// Every node process counts its allocations, so that the steady state of the whole process,
/// not only its step core, can be checked allocation-free (`aeroloop run` reports it).
#[global_allocator]
static ALLOCATOR: aeroloop_runtime::process::memory::CountingAllocator =
    aeroloop_runtime::process::memory::CountingAllocator;
fn main() -> std::process::ExitCode {
    aeroloop::cli::main()
}
