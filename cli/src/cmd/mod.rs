//! One module per subcommand: its flags and its wiring.

pub mod bench;
pub mod bench_engine;
pub mod bench_stack;
pub mod calibrate;
pub mod demo;
pub mod emulate;
pub mod eval;
pub mod eval_offline;
pub mod inspect;
pub mod npy;
pub mod record;
pub mod record_live;
pub mod render;
pub mod report;
pub mod teleop;
pub mod train;
pub mod worlds;

/// Parses `x,y,theta_degrees`.
pub fn parse_pose(s: &str) -> Result<mmae_sim::Pose, String> {
    let v: Vec<f64> =
        s.split(',').map(|p| p.trim().parse::<f64>().map_err(|e| format!("'{p}': {e}"))).collect::<Result<_, _>>()?;
    match v[..] {
        [x, y, deg] if v.iter().all(|x| x.is_finite()) => Ok(mmae_sim::Pose::from_degrees(x, y, deg)),
        _ => Err(format!("expected x,y,theta_degrees, got '{s}'")),
    }
}

/// Parses a robot model's name into its body (`p3dx`, `p3dx-sh`, `stage`).
pub fn parse_body(s: &str) -> Result<mmae_sim::Body, String> {
    s.parse()
}
