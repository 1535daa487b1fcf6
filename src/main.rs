//! The `rangesim` binary: parses arguments, calls the library, maps errors to an exit code.

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
