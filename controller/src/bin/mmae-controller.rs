//! `mmae-controller`: see `mmae_controller::cli`.

fn main() -> std::process::ExitCode {
    mmae_controller::cli::main()
}
