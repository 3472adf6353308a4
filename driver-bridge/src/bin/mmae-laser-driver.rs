//! `mmae-laser-driver`: publishes the scans of a SICK LMS200 (or of a recorded data set) on
//! `mmae/scan`, with a status report on `mmae/status` once a second. The command line is
//! `mmae_driver_bridge::laser_driver::cli`.

fn main() -> std::process::ExitCode {
    mmae_driver_bridge::laser_driver::cli::main()
}
