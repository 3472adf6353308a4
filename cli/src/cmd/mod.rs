//! One module per subcommand: its flags and its wiring.

pub mod bench;
pub mod bench_engine;
pub mod bench_eval;
pub mod bench_stack;
pub mod calibrate;
pub mod demo;
pub mod demo_watch;
pub mod emulate;
pub mod emulate_truth;
pub mod eval;
pub mod eval_offline;
pub mod inspect;
pub mod mcap;
pub mod mcap_decode;
pub mod mcap_import;
pub mod npy;
pub mod record;
pub mod record_live;
pub mod render;
pub mod report;
pub mod soak;
pub mod teleop;
pub mod train;
pub mod view;
pub mod view_bridge;
pub mod weights;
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

/// The robot whose body (footprint about the axle, laser mounting) a simulation uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RobotArg {
    /// ARIA's P3-DX: footprint 0.210 m ahead of and 0.301 m behind the axle, 0.425 m wide, the
    /// laser 18 mm ahead of the axle.
    P3dx,
    /// ARIA's P3-DX with the SH controller: as p3dx, the laser 21 mm ahead of the axle.
    P3dxSh,
    /// The paper's Stage robot: 0.455 m x 0.381 m centred on the axle, the laser at the centre.
    Stage,
}

impl RobotArg {
    /// Its body.
    pub fn body(self) -> mmae_sim::Body {
        match self {
            Self::P3dx => mmae_sim::Body::P3DX,
            Self::P3dxSh => mmae_sim::Body::P3DX_SH,
            Self::Stage => mmae_sim::Body::STAGE,
        }
    }
}
