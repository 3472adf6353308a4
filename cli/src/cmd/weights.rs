//! `mmae weights`: compact a model (weight matrices stored as f16 where its commands allow) and
//! compare the commands of two models.
//!
//! # The agreement windows
//!
//! Both subcommands judge a model by the commands the inference engine generates from a fixed
//! set of scans, [`agreement_drives`]: the reactive demonstrator drives, with 0.01 m of laser
//! noise and seed [`SEED`], for [`TICKS`] scans from the first start pose of each of the
//! built-in `short`, `long` and `curved` corridors and of a generated world (seed
//! [`GENERATED_SEED`]). No training set uses these seeds (the recordings use 1 and 3 for the
//! corridors and 21-28 for generated worlds), so these are held-out scans. Each drive runs
//! through a fresh engine in every mode of the model (ZCI and PGCI for an MMAE, the SMAE mode
//! for an SMAE), PGCI feeding back its own commands along the drive. The difference of two
//! models is the largest `|Δv|` (m/s) and `|Δω|` (rad/s) of the network's newest command before
//! any clamping, over every scan, drive and mode.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use mmae_engine::{Confidence, Engine, EngineConfig, Mode};
use mmae_sim::demonstrator::DemonstratorKind;
use mmae_sim::generate::{GeneratorConfig, generate};
use mmae_sim::record::{RecordConfig, RecordError, drive};
use mmae_sim::world::{World, WorldKind};
use mmae_weights::{ElementType, Model, ModelKind};

/// Seed of the demonstrator and the laser noise of the agreement drives.
pub const SEED: u64 = 9001;
/// Seed of the generated world among the agreement drives.
pub const GENERATED_SEED: u64 = 90;
/// Scans per agreement drive (30 s at 10 Hz).
pub const TICKS: usize = 300;
/// Laser noise of the agreement drives (standard deviation, metres).
const NOISE_M: f64 = 0.01;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    what: What,
}

#[derive(Debug, clap::Subcommand)]
enum What {
    /// Store weight matrices as f16 (half the bytes) where the model's commands still agree
    /// with the f32 model within the tolerance, largest matrix first.
    ///
    /// Each matrix in turn (largest first) is rounded to f16 on top of those already halved
    /// and kept so only if the commands over the agreement windows (held-out simulated scans
    /// of four worlds, every mode of the model; see `mmae weights check --help`) stay within
    /// the tolerance of the original. Prints the decision per matrix, the sizes and the final
    /// difference, measured again on the model as written; refuses to write a model that
    /// disagrees.
    Compact(CompactArgs),
    /// Compare the commands of two models of the same kind over the agreement windows.
    ///
    /// The windows: the reactive demonstrator's scans (seed 9001, 0.01 m laser noise, 300
    /// scans from the first start pose) in the built-in short, long and curved corridors and
    /// a generated world (seed 90), none of them used in training; every mode of the models
    /// (ZCI and PGCI for an MMAE, SMAE). Prints the largest difference of the generated
    /// linear (m/s) and angular (rad/s) velocity per mode; fails if it exceeds --tolerance.
    Check(CheckArgs),
}

#[derive(Debug, clap::Args)]
struct CompactArgs {
    /// The model to compact (.mmae).
    #[arg(value_name = "IN")]
    input: PathBuf,
    /// Where to write the compacted model (.mmae); never the input.
    #[arg(long, value_name = "OUT")]
    out: PathBuf,
    /// Largest difference of the commands (m/s and rad/s) from the input's accepted.
    #[arg(long, default_value_t = 1e-4)]
    tolerance: f32,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, clap::Args)]
struct CheckArgs {
    /// First model (.mmae).
    a: PathBuf,
    /// Second model (.mmae), of the same kind.
    b: PathBuf,
    /// Largest difference of the commands (m/s and rad/s) that counts as agreement.
    #[arg(long, default_value_t = 1e-4)]
    tolerance: f32,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

pub fn run(args: Args) -> Result<()> {
    match args.what {
        What::Compact(a) => run_compact(a),
        What::Check(a) => run_check(a),
    }
}

/// Scans of one agreement drive.
pub struct Drive {
    /// The world's name.
    pub world: String,
    /// The scans, in order.
    pub scans: Vec<[f32; mmae_engine::BEAMS]>,
}

/// The agreement windows (see the module's documentation), `ticks` scans per world.
pub fn agreement_drives(ticks: usize) -> Result<Vec<Drive>> {
    let mut worlds = Vec::new();
    for name in ["short", "long", "curved"] {
        worlds.push(World::builtin(name).with_context(|| format!("built-in world {name}"))?);
    }
    let g = generate(GENERATED_SEED, &GeneratorConfig::default());
    worlds.push(World {
        name: format!("generated-{GENERATED_SEED}"),
        kind: WorldKind::Map,
        grid: g.grid,
        start_poses: g.start_poses,
        source: None,
    });
    let config = RecordConfig {
        duration_s: ticks as f64 * mmae_sim::robot::CONTROL_PERIOD_S,
        seed: SEED,
        demonstrator: Some(DemonstratorKind::Reactive),
        noise_sigma_m: NOISE_M,
        ..RecordConfig::default()
    };
    worlds
        .iter()
        .map(|world| {
            let mut scans = Vec::with_capacity(ticks);
            let result = drive(world, &config, |tick| {
                scans.push(*tick.ranges);
                Ok(true)
            });
            match result {
                // A drive that ends against a wall still gave real scans up to there.
                Ok(_) | Err(RecordError::Collision { .. }) if !scans.is_empty() => {
                    Ok(Drive { world: world.name.clone(), scans })
                }
                Ok(_) => bail!("the agreement drive in {} gave no scans", world.name),
                Err(e) => Err(anyhow::Error::from(e).context(format!("agreement drive in {}", world.name))),
            }
        })
        .collect()
}

/// The modes a model runs in.
fn modes(kind: ModelKind) -> &'static [Mode] {
    match kind {
        ModelKind::Mmae => &[Mode::Zci, Mode::Pgci],
        ModelKind::Smae => &[Mode::Smae],
    }
}

/// One mode's generated `(v, ω)` at every scan of every drive, and the laser reconstruction
/// error where there is one.
struct ModeCommands {
    mode: Mode,
    commands: Vec<(f32, f32)>,
    errors: Vec<f32>,
}

/// Per mode of a model.
struct Commands {
    per_mode: Vec<ModeCommands>,
}

fn commands(model: &Model, drives: &[Drive]) -> Result<Commands> {
    let mut per_mode = Vec::new();
    for &mode in modes(model.kind) {
        // The reconstruction error is measured (it never changes the command with measure_only)
        // so that a change to the laser path shows in the report.
        let config = EngineConfig::new(mode).with_confidence(Confidence::measure_only());
        let mut engine = Engine::from_model(model, config).with_context(|| format!("loading the model for {mode}"))?;
        let (mut out, mut errors) = (Vec::new(), Vec::new());
        for d in drives {
            engine.reset();
            for scan in &d.scans {
                engine.push_scan(scan).with_context(|| format!("a scan of the drive in {}", d.world))?;
                let o = engine.step();
                out.push((o.generated_linear_mps, o.generated_angular_rps));
                errors.extend(o.confidence);
            }
        }
        per_mode.push(ModeCommands { mode, commands: out, errors });
    }
    Ok(Commands { per_mode })
}

/// How far two models' commands are apart.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Difference {
    linear_mps: f32,
    angular_rps: f32,
    /// Largest relative difference of the laser reconstruction error.
    reconstruction_rel: f32,
}

impl Difference {
    /// The larger of the two command differences; NaN counts as infinitely far.
    fn max(&self) -> f32 {
        let m = self.linear_mps.max(self.angular_rps);
        if self.linear_mps.is_nan() || self.angular_rps.is_nan() { f32::INFINITY } else { m }
    }

    fn merge(self, o: Difference) -> Difference {
        Difference {
            linear_mps: nan_max(self.linear_mps, o.linear_mps),
            angular_rps: nan_max(self.angular_rps, o.angular_rps),
            reconstruction_rel: nan_max(self.reconstruction_rel, o.reconstruction_rel),
        }
    }
}

/// The maximum, NaN winning.
fn nan_max(a: f32, b: f32) -> f32 {
    if a.is_nan() || b.is_nan() { f32::NAN } else { a.max(b) }
}

/// Per mode and overall.
fn difference(a: &Commands, b: &Commands) -> (Vec<(Mode, Difference)>, Difference) {
    let mut per_mode = Vec::new();
    let mut total = Difference::default();
    for (ma, mb) in a.per_mode.iter().zip(&b.per_mode) {
        let mut d = Difference::default();
        for (x, y) in ma.commands.iter().zip(&mb.commands) {
            d.linear_mps = nan_max(d.linear_mps, (x.0 - y.0).abs());
            d.angular_rps = nan_max(d.angular_rps, (x.1 - y.1).abs());
        }
        for (x, y) in ma.errors.iter().zip(&mb.errors) {
            d.reconstruction_rel = nan_max(d.reconstruction_rel, (x - y).abs() / y.abs().max(1e-12));
        }
        total = total.merge(d);
        per_mode.push((ma.mode, d));
    }
    (per_mode, total)
}

/// What happened to one stored matrix.
#[derive(Debug, Clone, PartialEq)]
pub struct Decision {
    /// The layer's name.
    pub layer: String,
    /// Its `outputs × inputs`.
    pub shape: (u32, u32),
    /// Stored as f16 in the result.
    pub halved: bool,
    /// Why, in a few words.
    pub reason: &'static str,
    /// The model's difference from the input with this matrix (and those halved before) as
    /// f16; `None` when it was not tried.
    pub difference: Option<(f32, f32)>,
}

/// The result of [`compact`].
pub struct Compacted {
    /// The model to write.
    pub model: Model,
    /// One decision per stored matrix, in the order tried (largest first).
    pub decisions: Vec<Decision>,
    /// The written model's difference from the input, measured on the model decoded from the
    /// bytes that will be written.
    final_difference: Difference,
    /// The bytes to write.
    pub bytes: Vec<u8>,
}

/// Halves the matrices of `input` greedily, largest first, keeping each only while the
/// commands over `drives` stay within `tolerance` of the input's; fails if the model as
/// encoded disagrees.
pub fn compact(input: &Model, drives: &[Drive], tolerance: f32) -> Result<Compacted> {
    if !(tolerance.is_finite() && tolerance >= 0.0) {
        bail!("--tolerance must be a finite number >= 0 (m/s and rad/s), got {tolerance}");
    }
    let reference = commands(input, drives)?;
    let mut order: Vec<usize> = (0..input.layers.len()).filter(|&i| !input.layers[i].is_tied()).collect();
    // Largest first: they save the most; ties in size go in layer order.
    order.sort_by_key(|&i| std::cmp::Reverse(input.layers[i].weights.len()));
    let mut current = input.clone();
    let mut decisions = Vec::new();
    for i in order {
        let layer = &current.layers[i];
        let mut decision = Decision {
            layer: layer.name.clone(),
            shape: (layer.outputs, layer.inputs),
            halved: false,
            reason: "",
            difference: None,
        };
        if layer.element_type() == Some(ElementType::F16) {
            decision.halved = true;
            decision.reason = "already f16";
            decisions.push(decision);
            continue;
        }
        let mut candidate = current.clone();
        candidate.layers[i].round_weights_to_f16();
        if candidate.layers[i].weights.iter().any(|w| !w.is_finite()) {
            decision.reason = "beyond the f16 range";
            decisions.push(decision);
            continue;
        }
        let (_, d) = difference(&commands(&candidate, drives)?, &reference);
        decision.difference = Some((d.linear_mps, d.angular_rps));
        if d.max() <= tolerance {
            decision.halved = true;
            decision.reason = "within tolerance";
            current = candidate;
        } else {
            decision.reason = "over tolerance";
        }
        decisions.push(decision);
    }
    // Judge what will be on disk, not the model in memory.
    let bytes = mmae_weights::to_bytes(&current)?;
    let written = mmae_weights::from_bytes(&bytes).context("decoding the compacted model")?;
    let (_, final_difference) = difference(&commands(&written, drives)?, &reference);
    if final_difference.max() > tolerance {
        bail!(
            "the compacted model disagrees with the input by {:.3e} m/s, {:.3e} rad/s (tolerance {tolerance:e}); nothing written",
            final_difference.linear_mps,
            final_difference.angular_rps
        );
    }
    Ok(Compacted { model: written, decisions, final_difference, bytes })
}

fn load(path: &Path) -> Result<Model> {
    mmae_weights::load_path(path).with_context(|| format!("loading {}", path.display()))
}

fn describe(drives: &[Drive]) -> String {
    let names: Vec<String> = drives.iter().map(|d| format!("{} ({})", d.world, d.scans.len())).collect();
    names.join(", ")
}

fn run_compact(args: CompactArgs) -> Result<()> {
    if args.out.exists() && std::fs::canonicalize(&args.out).ok() == std::fs::canonicalize(&args.input).ok() {
        bail!("--out {} is the input; write the compacted model to another file", args.out.display());
    }
    let input = load(&args.input)?;
    let in_bytes = std::fs::metadata(&args.input).with_context(|| format!("reading {}", args.input.display()))?.len();
    let drives = agreement_drives(TICKS)?;
    let c = compact(&input, &drives, args.tolerance)?;
    mmae_weights::save_path(&args.out, &c.model).with_context(|| format!("writing {}", args.out.display()))?;
    let out_bytes = c.bytes.len() as u64;
    let d = c.final_difference;
    if args.json {
        let matrices: Vec<_> = c
            .decisions
            .iter()
            .map(|m| {
                serde_json::json!({
                    "layer": m.layer,
                    "shape": [m.shape.0, m.shape.1],
                    "stored": if m.halved { "f16" } else { "f32" },
                    "reason": m.reason,
                    "linear_diff_mps": m.difference.map(|x| x.0),
                    "angular_diff_rps": m.difference.map(|x| x.1),
                })
            })
            .collect();
        println!(
            "{}",
            serde_json::json!({
                "input": args.input.display().to_string(),
                "out": args.out.display().to_string(),
                "tolerance": args.tolerance,
                "windows": drives.iter().map(|d| d.scans.len()).sum::<usize>(),
                "modes": modes(input.kind).iter().map(|m| m.name()).collect::<Vec<_>>(),
                "matrices": matrices,
                "bytes_before": in_bytes,
                "bytes_after": out_bytes,
                "linear_diff_mps": d.linear_mps,
                "angular_diff_rps": d.angular_rps,
                "reconstruction_rel_diff": d.reconstruction_rel,
            })
        );
        return Ok(());
    }
    let mode_names: Vec<&str> = modes(input.kind).iter().map(|m| m.label()).collect();
    println!("agreement windows: {}; modes {}", describe(&drives), mode_names.join(", "));
    println!("{:<16} {:>12} {:>6}  {:>13} {:>14}  why", "matrix", "shape", "stored", "max |dv| m/s", "max |dw| rad/s");
    for m in &c.decisions {
        let (dv, dw) = match m.difference {
            Some((v, w)) => (format!("{v:.3e}"), format!("{w:.3e}")),
            None => ("-".into(), "-".into()),
        };
        let shape = format!("{} x {}", m.shape.0, m.shape.1);
        let stored = if m.halved { "f16" } else { "f32" };
        println!("{:<16} {shape:>12} {stored:>6}  {dv:>13} {dw:>14}  {}", m.layer, m.reason);
    }
    println!("size: {in_bytes} -> {out_bytes} bytes ({:.1}%)", 100.0 * out_bytes as f64 / (in_bytes.max(1)) as f64);
    println!(
        "written model: max |dv| {:.3e} m/s, max |dw| {:.3e} rad/s (tolerance {:e}), reconstruction error within {:.2e} relative -> {}",
        d.linear_mps,
        d.angular_rps,
        args.tolerance,
        d.reconstruction_rel,
        args.out.display()
    );
    Ok(())
}

fn run_check(args: CheckArgs) -> Result<()> {
    let (a, b) = (load(&args.a)?, load(&args.b)?);
    if a.kind != b.kind {
        bail!(
            "{} is an {} and {} an {}; only models of one kind run in the same modes",
            args.a.display(),
            a.kind,
            args.b.display(),
            b.kind
        );
    }
    let drives = agreement_drives(TICKS)?;
    let (per_mode, total) = difference(&commands(&a, &drives)?, &commands(&b, &drives)?);
    let agree = total.max() <= args.tolerance;
    if args.json {
        let modes: serde_json::Map<String, serde_json::Value> = per_mode
            .iter()
            .map(|(m, d)| {
                (
                    m.name().to_string(),
                    serde_json::json!({ "linear_diff_mps": d.linear_mps, "angular_diff_rps": d.angular_rps, "reconstruction_rel_diff": d.reconstruction_rel }),
                )
            })
            .collect();
        println!(
            "{}",
            serde_json::json!({
                "a": args.a.display().to_string(),
                "b": args.b.display().to_string(),
                "windows": drives.iter().map(|d| d.scans.len()).sum::<usize>(),
                "modes": modes,
                "linear_diff_mps": total.linear_mps,
                "angular_diff_rps": total.angular_rps,
                "tolerance": args.tolerance,
                "agree": agree,
            })
        );
    } else {
        println!("agreement windows: {}", describe(&drives));
        for (m, d) in &per_mode {
            println!(
                "{:<10} max |dv| {:.3e} m/s, max |dw| {:.3e} rad/s, reconstruction error within {:.2e} relative",
                m.label(),
                d.linear_mps,
                d.angular_rps,
                d.reconstruction_rel
            );
        }
    }
    if !agree {
        bail!(
            "{} and {} disagree by {:.3e} m/s, {:.3e} rad/s (tolerance {:e})",
            args.a.display(),
            args.b.display(),
            total.linear_mps,
            total.angular_rps,
            args.tolerance
        );
    }
    if !args.json {
        println!("agree within {:e} m/s and rad/s", args.tolerance);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A few scans of each agreement world, enough to tell models apart and quick in a test.
    fn short_drives() -> Vec<Drive> {
        agreement_drives(12).unwrap()
    }

    #[test]
    fn the_drives_are_deterministic_and_cover_four_worlds() {
        let (a, b) = (short_drives(), short_drives());
        let names: Vec<&str> = a.iter().map(|d| d.world.as_str()).collect();
        assert_eq!(names, ["short", "long", "curved", "generated-90"]);
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(x.scans.len(), 12);
            assert_eq!(x.scans, y.scans);
        }
        // Real scans: walls in reach, not the constant "nothing there".
        assert!(a.iter().all(|d| d.scans.iter().all(|s| s.iter().any(|&r| r < 5.0))));
    }

    #[test]
    fn compaction_keeps_the_commands_within_the_tolerance_and_shrinks_the_file() {
        let drives = short_drives();
        for kind in [ModelKind::Mmae, ModelKind::Smae] {
            let model = Model::random(kind, false, (64, 8, 32), 5);
            let before = mmae_weights::to_bytes(&model).unwrap().len();
            let tolerance = 1e-4;
            let c = compact(&model, &drives, tolerance).unwrap();
            // Measured independently of the compaction's own bookkeeping.
            let (_, d) = difference(&commands(&c.model, &drives).unwrap(), &commands(&model, &drives).unwrap());
            assert!(d.max() <= tolerance, "{kind}: {d:?}");
            assert_eq!(d, c.final_difference);
            let stored = model.layers.iter().filter(|l| !l.is_tied()).count();
            assert_eq!(c.decisions.len(), stored);
            // Largest first.
            let sizes: Vec<u64> = c.decisions.iter().map(|m| u64::from(m.shape.0) * u64::from(m.shape.1)).collect();
            assert!(sizes.windows(2).all(|p| p[0] >= p[1]), "{sizes:?}");
            // Small random weights barely move the commands in f16: something is halved, and
            // exactly the halved matrices are stored as f16.
            assert!(c.decisions.iter().any(|m| m.halved), "{kind}: {:?}", c.decisions);
            for m in &c.decisions {
                let layer = c.model.layer(&m.layer).unwrap();
                let expected = if m.halved { ElementType::F16 } else { ElementType::F32 };
                assert_eq!(layer.element_type(), Some(expected), "{}", m.layer);
                if m.halved {
                    assert!(m.difference.unwrap().0 <= tolerance && m.difference.unwrap().1 <= tolerance);
                }
            }
            assert!(c.bytes.len() < before, "{kind}: {} vs {before}", c.bytes.len());
            assert_eq!(mmae_weights::from_bytes(&c.bytes).unwrap(), c.model);
            // Compacting the result again changes nothing.
            let again = compact(&c.model, &drives, tolerance).unwrap();
            assert_eq!(again.bytes, c.bytes);
        }
    }

    #[test]
    fn a_zero_tolerance_keeps_every_matrix_that_changes_a_command() {
        let drives = short_drives();
        let model = Model::random(ModelKind::Smae, false, (64, 8, 32), 6);
        let c = compact(&model, &drives, 0.0).unwrap();
        let (_, d) = difference(&commands(&c.model, &drives).unwrap(), &commands(&model, &drives).unwrap());
        assert_eq!(d.max(), 0.0);
        for m in &c.decisions {
            let (v, w) = m.difference.unwrap();
            assert_eq!(m.halved, v == 0.0 && w == 0.0, "{m:?}");
        }
        assert!(compact(&model, &drives, f32::NAN).is_err());
        assert!(compact(&model, &drives, -1.0).is_err());
    }

    #[test]
    fn different_models_disagree_and_a_model_agrees_with_itself() {
        let drives = short_drives();
        let a = Model::random(ModelKind::Mmae, false, (64, 8, 32), 1);
        let b = Model::random(ModelKind::Mmae, false, (64, 8, 32), 2);
        let (ca, cb) = (commands(&a, &drives).unwrap(), commands(&b, &drives).unwrap());
        let (per_mode, total) = difference(&ca, &cb);
        assert_eq!(per_mode.iter().map(|(m, _)| *m).collect::<Vec<_>>(), [Mode::Zci, Mode::Pgci]);
        assert!(total.max() > 1e-3, "{total:?}");
        assert_eq!(difference(&ca, &commands(&a, &drives).unwrap()).1.max(), 0.0);
    }
}
