//! `mmae eval-offline`: command errors of trained models on held-out recorded data, and the
//! paper's Figures 5 and 6 (scans of a window, generated against true commands over time).

use anyhow::{Context, Result};
use mmae_sim::dataset::Dataset;
use mmae_train::data::split_frames;
use mmae_train::offline::{Mode, OfflineResult, evaluate};
use mmae_train::plot::{CommandFigure, command_figure_png};
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Weights files to evaluate; an MMAE runs in ZCI and PGCI mode, an SMAE in SMAE mode
    /// [default: the shipped mmae.mmae and smae.mmae, from weights/shipped/ here, the
    /// checkout's or /usr/local/share/mmae/weights/].
    #[arg(long)]
    weights: Vec<PathBuf>,
    /// Recorded data set (.mmds).
    #[arg(long)]
    data: PathBuf,
    /// Use the held-out block at the end of the data set, this fraction of its frames (as in
    /// training); 1 uses every frame.
    #[arg(long, default_value_t = 0.17)]
    validation_fraction: f64,
    /// Figure of generated against true commands (PNG).
    #[arg(long, default_value = "eval-offline.png")]
    figure: PathBuf,
    /// Length of the stretch drawn in the figure, in seconds.
    #[arg(long, default_value_t = 30.0)]
    stretch: f64,
    /// Print the results as one JSON object.
    #[arg(long)]
    json: bool,
}

pub fn run(args: Args) -> Result<()> {
    let data = Dataset::read(&args.data).with_context(|| format!("reading {}", args.data.display()))?;
    let (_, held_out) = split_frames(&data.frames, args.validation_fraction.clamp(0.0, 1.0));
    let period = data.header.period_s as f64;
    let mut results: Vec<(PathBuf, OfflineResult)> = Vec::new();
    let weights = if args.weights.is_empty() {
        use mmae_weights::shipped::{Shipped, path};
        vec![path(Shipped::Mmae)?, path(Shipped::Smae)?]
    } else {
        args.weights.clone()
    };
    for path in &weights {
        let model = mmae_weights::load_path(path).with_context(|| format!("loading {}", path.display()))?;
        for &mode in Mode::of(&model) {
            results.push((path.clone(), evaluate(&model, held_out, period, mode, 0)?));
        }
    }
    if args.json {
        let list: Vec<_> = results
            .iter()
            .map(|(p, r)| {
                serde_json::json!({
                    "weights": p.display().to_string(),
                    "mode": r.mode.label(),
                    "windows": r.generated.len(),
                    "linear_rmse_mps": r.linear_rmse_mps,
                    "angular_rmse_rps": r.angular_rmse_rps,
                    "normalised_mse": r.normalised_mse,
                })
            })
            .collect();
        println!(
            "{}",
            serde_json::json!({ "data": args.data.display().to_string(), "frames": held_out.len(), "results": list })
        );
    } else {
        println!("{} held-out frames of {}", held_out.len(), args.data.display());
        println!(
            "{:<10} {:>8} {:>16} {:>17} {:>15}  weights",
            "mode", "windows", "linear RMSE m/s", "angular RMSE rad/s", "normalised MSE"
        );
        for (p, r) in &results {
            println!(
                "{:<10} {:>8} {:>16.4} {:>17.4} {:>15.4}  {}",
                r.mode.label(),
                r.generated.len(),
                r.linear_rmse_mps,
                r.angular_rmse_rps,
                r.normalised_mse,
                p.display()
            );
        }
    }
    // The figure: the first window of the stretch, and the commands over the stretch.
    if let Some((_, first)) = results.first() {
        let n = ((args.stretch / period).round() as usize).clamp(1, first.frame_index.len().max(1));
        if first.frame_index.len() >= n && n > 0 {
            let idx = &first.frame_index[..n];
            let newest = idx[0];
            let scans_m = (newest + 1 - mmae_train::data::SEQUENCE_LENGTH..=newest)
                .map(|k| held_out[k].ranges_m.to_vec())
                .collect();
            let figure = CommandFigure {
                title: format!("{} (held-out data)", args.data.display()),
                scans_m,
                range_max_m: data.header.sensor.range_max_m,
                time_s: idx.iter().map(|&k| held_out[k].stamp_s - held_out[idx[0]].stamp_s).collect(),
                linear_true: idx.iter().map(|&k| held_out[k].linear_mps as f64).collect(),
                angular_true: idx.iter().map(|&k| held_out[k].angular_rps as f64).collect(),
                generated: results
                    .iter()
                    .map(|(p, r)| {
                        let g = &r.generated[..n];
                        let stem = p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
                        (
                            format!("{} ({stem})", r.mode.label()),
                            g.iter().map(|c| c.0 as f64).collect(),
                            g.iter().map(|c| c.1 as f64).collect(),
                        )
                    })
                    .collect(),
            };
            command_figure_png(&args.figure, &figure)?;
            if !args.json {
                println!("figure: {}", args.figure.display());
            }
        }
    }
    Ok(())
}
