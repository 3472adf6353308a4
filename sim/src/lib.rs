//! # mmae-sim
//!
//! A deterministic, faster-than-real-time simulator of a Pioneer P3-DX with a SICK LMS200 laser,
//! standing in for the Stage simulation of Sergeant et al. (ACRA 2015). It provides:
//!
//! - [`World`]s: ROS map_server maps ([`mapserver`]), ARIA `.map` files ([`ariamap`]), the
//!   built-in corridors (`endless`, `short`, `long`, `curved`), a generator of random complex
//!   worlds ([`generate`]) and one of office buildings drawn the way scanned maps are ([`building`]);
//! - the [`Laser`] (181 beams over 180 degrees, exact ray casting against the grid, optional
//!   Gaussian noise) and the [`Robot`] (differential drive, footprint collision, optional
//!   actuator dynamics) with its [`Body`] (footprint about the axle and laser mounting of the
//!   P3-DX as ARIA gives them, or the paper's Stage body);
//! - [`Demonstrator`]s that drive like a teleoperator or a local planner, to record
//!   [`dataset`]s of scans and commands;
//! - time-to-collision [`trial`]s for any [`Policy`].
//!
//! ```
//! use mmae_sim::{Laser, LaserConfig, Pose, World};
//!
//! let world = World::resolve("short").unwrap();
//! let laser = Laser::new(LaserConfig::default());
//! let mut ranges = [0.0f32; mmae_sim::BEAMS];
//! laser.scan(&world.grid, &Pose::new(0.0, 0.0, 0.0), &mut ranges);
//! // Straight ahead the wall is 6.5 m away; to the left (beam 180) the wall is 1 m away.
//! assert!((ranges[90] - 6.5).abs() < 1e-4);
//! assert!((ranges[180] - 1.0).abs() < 1e-4);
//! ```
#![deny(missing_docs)]

pub mod ariamap;
pub mod body;
pub mod building;
pub mod canvas;
pub use mmae_dataset as dataset;
pub mod demonstrator;
pub mod generate;
pub mod geometry;
pub mod grid;
pub mod laser;
pub mod mapserver;
pub mod npy;
pub mod planner;
pub mod poses;
pub mod reactive;
pub mod record;
pub mod render;
pub mod robot;
pub mod shared_worlds;
pub mod trajectory;
pub mod trial;
pub mod world;

pub use body::Body;
pub use demonstrator::Demonstrator;
pub use geometry::Pose;
pub use grid::Grid;
pub use laser::{BEAMS, Laser, LaserConfig};
pub use robot::{Robot, RobotConfig};
pub use trial::Policy;
pub use world::World;

// A data set frame holds one scan of this laser.
const _: () = assert!(laser::BEAMS == dataset::BEAMS);
