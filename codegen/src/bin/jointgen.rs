//! The `jointgen` command: see [`jointgen::cli`].

fn main() -> std::process::ExitCode {
    jointgen::cli::main()
}
