//! The one aeroloop binary: every command and every node process.
fn main() -> std::process::ExitCode {
    aeroloop::cli::main()
}
