//! The simulator's laser and true pose, for a bridge connected to MobileSim, AMRISim or the
//! emulator's ARCOS port (`sim_laser`): the laser comes over the robot connection in packets
//! ([`crate::arcos::sim`]), and this puts each sweep together and turns it into the
//! [`LaserScan`] the laser driver would publish for a real LMS200, so the controller drives a
//! simulated robot with no laser driver.
//!
//! - The sweep asked for is the LMS200's: 181 readings from -90 to +90 degrees at 1 degree. A
//!   simulator that sends another number of readings is refused (logged, counted, no scan):
//!   its field of view or resolution is not the one the network was trained on, and resampling
//!   it silently would feed the network beams at the wrong angles.
//! - The beams mean what they mean from the laser driver: a reading past the LMS200's measuring
//!   range in millimetre mode (8 m) is `+inf` ("no return"), a reading whose packet was lost is
//!   NaN ("not measured"); both are invalid and counted in `invalid_beams`.
//! - Scans are stamped when their last packet is received (the simulator sends no measurement
//!   time) and flagged [`scan_flags::SIMULATED`].
//! - SIMSTAT's true pose becomes a [`GroundTruth`], with the distance driven and the contacts
//!   (a stalled wheel or a pressed bumper in the SIPs) counted as collisions.

use mmae_ipc::{GroundTruth, LaserScan, scan_flags, truth_flags};

use crate::arcos::command;
use crate::arcos::sim::{self, AssembledSweep, LaserPacket, SimStat, SweepAssembler, WrongSweepSize};
use crate::arcos::sip::StandardSip;

/// Readings of the sweep asked for.
const READINGS: u16 = LaserScan::BEAMS as u16;

/// SIM_STAT's argument: a SIMSTAT packet with every SIP cycle.
const SIM_STAT_EVERY_CYCLE: i32 = 2;

/// Faster than any Pioneer drives (a P3-DX's maximum is 2.2 m/s): a true pose that moved
/// faster was placed (SIM_SET_POSE, the simulator's user), not driven, and adds no distance.
const PLACED_SPEED_MPS: f64 = 3.0;
/// Slack on that for the poses' millimetre rounding and the packets' arrival jitter, metres.
const PLACED_SLACK_M: f64 = 0.05;

/// The range of a reading, metres, by the laser driver's meanings: `+inf` past the LMS200's
/// millimetre-mode range, NaN for a reading that never came.
pub fn range_m(reading_mm: Option<u16>) -> f32 {
    match reading_mm {
        None => f32::NAN,
        Some(mm) => {
            let m = f32::from(mm) * 1e-3;
            if m > LaserScan::LMS200_MM_MODE_RANGE_MAX_M { f32::INFINITY } else { m }
        }
    }
}

/// The scan of an assembled sweep (181 readings, beam 0 at -90 degrees).
pub fn scan_of(sweep: &AssembledSweep, stamp_ns: u64, seq: u64) -> LaserScan {
    let mut scan = LaserScan::new_lms200(stamp_ns, seq);
    for (range, &reading) in scan.ranges_m.iter_mut().zip(&sweep.ranges_mm) {
        *range = range_m(reading);
    }
    scan.flags |= scan_flags::SIMULATED;
    scan.recount_invalid();
    scan
}

/// Appends the commands that set the simulator's laser up as an LMS200 (-90..+90 degrees at 1
/// degree, standard packets) and ask for a SIMSTAT every cycle.
pub fn encode_setup(out: &mut Vec<u8>) {
    sim::encode_laser_setup(false, out);
    command::encode_int(sim::id::SIM_STAT, SIM_STAT_EVERY_CYCLE, out);
}

/// Appends SIM_SET_POSE for a pose in metres and radians.
pub fn encode_place(x_m: f64, y_m: f64, theta_rad: f64, out: &mut Vec<u8>) {
    sim::encode_set_pose(
        (x_m * 1e3).round() as i32,
        (y_m * 1e3).round() as i32,
        theta_rad.to_degrees().round() as i32,
        out,
    );
}

/// The sweeps and the true pose of one simulated robot.
#[derive(Debug, Clone)]
pub struct SimLaser {
    assembler: SweepAssembler,
    scan_seq: u64,
    truth_seq: u64,
    /// The last true position and when it came.
    last_position: Option<(f64, f64, u64)>,
    distance_m: f64,
    collisions: u64,
    in_contact: bool,
    /// Sweeps published.
    pub sweeps: u64,
    /// Sweeps refused for their size.
    pub refused: u64,
    /// Sweeps published with readings missing (a lost packet).
    pub incomplete: u64,
}

impl Default for SimLaser {
    fn default() -> Self {
        Self::new()
    }
}

impl SimLaser {
    /// Nothing received yet.
    pub fn new() -> Self {
        Self {
            assembler: SweepAssembler::new(READINGS),
            scan_seq: 0,
            truth_seq: 0,
            last_position: None,
            distance_m: 0.0,
            collisions: 0,
            in_contact: false,
            sweeps: 0,
            refused: 0,
            incomplete: 0,
        }
    }

    /// Forgets a sweep under way (the connection was lost); counters and the distance stay.
    pub fn reset(&mut self) {
        self.assembler = SweepAssembler::new(READINGS);
        self.last_position = None;
    }

    /// Takes a laser packet received at `now_ns`; each sweep it ends is given to `done`: the
    /// scan to publish, or why the sweep was refused.
    pub fn on_packet(
        &mut self,
        packet: &LaserPacket,
        now_ns: u64,
        mut done: impl FnMut(Result<&LaserScan, WrongSweepSize>),
    ) {
        let mut ended = Vec::with_capacity(1);
        self.assembler.push(packet, |result| ended.push(result));
        for result in ended {
            match result {
                Ok(sweep) => {
                    self.scan_seq += 1;
                    self.sweeps += 1;
                    self.incomplete += u64::from(sweep.missing > 0);
                    done(Ok(&scan_of(&sweep, now_ns, self.scan_seq)));
                }
                Err(wrong) => {
                    self.refused += 1;
                    done(Err(wrong));
                }
            }
        }
    }

    /// Notes a SIP: a stalled wheel or a pressed bumper starts a contact (one collision).
    pub fn on_sip(&mut self, sip: &StandardSip) {
        let contact = sip.stall_left() || sip.stall_right() || sip.front_bumpers() != 0 || sip.rear_bumpers() != 0;
        if contact && !self.in_contact {
            self.collisions += 1;
        }
        self.in_contact = contact;
    }

    /// The ground truth of a SIMSTAT received at `now_ns`, with the velocities of the last SIP.
    pub fn truth_of(&mut self, stat: &SimStat, now_ns: u64, linear_mps: f32, angular_rps: f32) -> GroundTruth {
        let (x, y) = (f64::from(stat.x_mm) * 1e-3, f64::from(stat.y_mm) * 1e-3);
        if let Some((x0, y0, t0)) = self.last_position {
            let step = (x - x0).hypot(y - y0);
            let drivable = PLACED_SPEED_MPS * now_ns.saturating_sub(t0) as f64 * 1e-9 + PLACED_SLACK_M;
            if step <= drivable {
                self.distance_m += step;
            }
        }
        self.last_position = Some((x, y, now_ns));
        self.truth_seq += 1;
        // The simulator's map is its own: no world to name.
        let mut truth = GroundTruth::new(now_ns, self.truth_seq, "");
        truth.x_m = x;
        truth.y_m = y;
        truth.theta_rad = f64::from(stat.theta_deg).to_radians();
        truth.distance_m = self.distance_m;
        truth.collisions = self.collisions;
        truth.linear_mps = linear_mps;
        truth.angular_rps = angular_rps;
        if self.in_contact {
            truth.flags |= truth_flags::IN_CONTACT;
        }
        truth
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arcos::packet::{Packet, PacketParser};

    fn packets(total: u16, per: usize, lose: Option<usize>) -> Vec<LaserPacket> {
        (0..total)
            .collect::<Vec<_>>()
            .chunks(per)
            .enumerate()
            .filter(|(k, _)| Some(*k) != lose)
            .map(|(_, c)| LaserPacket {
                total,
                first: c[0],
                ranges_mm: c.iter().map(|i| 500 + 50 * i).collect(),
                extended: false,
            })
            .collect()
    }

    fn run(sim: &mut SimLaser, packets: &[LaserPacket]) -> Vec<Result<LaserScan, WrongSweepSize>> {
        let mut got = Vec::new();
        for p in packets {
            sim.on_packet(p, 7_000, |u| got.push(u.copied()));
        }
        got
    }

    #[test]
    fn a_sweep_in_packets_becomes_an_lms200_scan_with_the_drivers_meanings() {
        let mut sim = SimLaser::new();
        let got = run(&mut sim, &packets(181, 40, None));
        let [Ok(scan)] = &got[..] else { panic!("{got:?}") };
        assert_eq!((scan.stamp_ns, scan.seq), (7_000, 1));
        assert_eq!(scan.angle_min_rad, LaserScan::LMS200_ANGLE_MIN_RAD);
        // Millimetres to metres as the laser driver converts an LMS200's.
        let m = |mm: u16| f32::from(mm) * 1e-3;
        assert_eq!(scan.ranges_m[0], m(500));
        assert_eq!(scan.ranges_m[100], m(5500));
        // 500 + 50 i mm passes 8 m at beam 151: beyond range, +inf and invalid.
        assert_eq!(scan.ranges_m[150], m(8000));
        assert_eq!(scan.ranges_m[151], f32::INFINITY);
        assert_eq!(scan.invalid_beams, 30);
        assert_ne!(scan.flags & scan_flags::SIMULATED, 0);
        assert!(scan.validate().is_ok());
    }

    #[test]
    fn a_lost_packet_leaves_nan_beams_and_a_wrong_size_is_refused() {
        let mut sim = SimLaser::new();
        let got = run(&mut sim, &packets(181, 40, Some(1)));
        let [Ok(scan)] = &got[..] else { panic!("{got:?}") };
        assert!(scan.ranges_m[40..80].iter().all(|r| r.is_nan()));
        assert_eq!(scan.ranges_m[80], f32::from(4500u16) * 1e-3);
        assert_eq!(scan.invalid_beams, 40 + 30);
        assert_eq!(sim.incomplete, 1);
        let got = run(&mut sim, &packets(361, 60, None));
        assert_eq!(got, [Err(WrongSweepSize { total: 361, expected: 181 })]);
        assert_eq!((sim.sweeps, sim.refused), (1, 1));
    }

    #[test]
    fn contacts_count_once_and_the_distance_follows_the_true_pose() {
        let mut sim = SimLaser::new();
        let mut sip = StandardSip::default();
        sim.on_sip(&sip);
        sip.stall_bumpers = StandardSip::stall_bumpers_word(true, false, 0, 0);
        sim.on_sip(&sip);
        sim.on_sip(&sip);
        let stat = |x_mm, y_mm, theta_deg| SimStat { x_mm, y_mm, theta_deg, ..SimStat::default() };
        let s = 1_000_000_000;
        sim.truth_of(&stat(1000, 0, 0), s, 0.0, 0.0);
        // Placed 5 m away within 0.1 s: not driven.
        sim.truth_of(&stat(6000, 0, 0), s + s / 10, 0.0, 0.0);
        // Driven 5 m in 5 s.
        let t = sim.truth_of(&stat(9000, 4000, 90), 6 * s + s / 10, 0.3, 0.1);
        assert_eq!((t.x_m, t.y_m, t.distance_m, t.collisions), (9.0, 4.0, 5.0, 1));
        assert!((t.theta_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert_ne!(t.flags & truth_flags::IN_CONTACT, 0);
        assert_eq!((t.seq, t.linear_mps), (3, 0.3));
    }

    #[test]
    fn the_setup_asks_for_an_lms200_sweep_and_a_simstat_every_cycle() {
        let mut out = Vec::new();
        encode_setup(&mut out);
        encode_place(1.5, -2.0, std::f64::consts::PI, &mut out);
        let mut ids = Vec::new();
        PacketParser::new().feed(&out, |r| {
            let p: Packet<'_> = r.unwrap();
            ids.push(p.id);
            if p.id == sim::id::SIM_SET_POSE {
                assert_eq!(sim::decode_set_pose(p).unwrap(), (1500, -2000, 180));
            }
        });
        assert_eq!(ids, [231, 232, 233, 230, 237, 224]);
    }
}
