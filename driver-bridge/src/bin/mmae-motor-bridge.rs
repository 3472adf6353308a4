//! `mmae-motor-bridge`: drives a Pioneer P3-DX over ARCOS with the velocity commands of
//! `mmae/cmd_vel`, and publishes its odometry on `mmae/odom`.

//! The command line is `mmae_driver_bridge::motor_bridge::cli`.

fn main() -> std::process::ExitCode {
    mmae_driver_bridge::motor_bridge::cli::main()
}
