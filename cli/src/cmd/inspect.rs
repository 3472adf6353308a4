//! `mmae inspect`: the summary of a data set file.

use anyhow::Result;
use mmae_sim::dataset::Dataset;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// A data set (.mmds) or a weights file (.mmae); the kind is told by the file's magic bytes.
    file: PathBuf,
}

pub fn run(args: Args) -> Result<()> {
    let mut magic = [0u8; 8];
    let n = std::fs::File::open(&args.file)
        .and_then(|mut f| std::io::Read::read(&mut f, &mut magic))
        .map_err(|e| anyhow::anyhow!("{}: {e}", args.file.display()))?;
    if n == 8 && magic == mmae_weights::MAGIC {
        let model = mmae_weights::load_path(&args.file).map_err(|e| anyhow::anyhow!("{}: {e}", args.file.display()))?;
        println!("weights file {}", args.file.display());
        print!("{}", model.summary());
        return Ok(());
    }
    let (data, damage) = Dataset::read_recovering(&args.file)?;
    let h = &data.header;
    let s = &h.sensor;
    println!("data set    {}", args.file.display());
    println!("format      version {}", h.version);
    println!("world       {}", h.world);
    println!("source      {}", h.source);
    println!("created by  {}", h.created_by);
    if let Some(seed) = h.seed {
        println!("seed        {seed}");
    }
    println!(
        "sensor      {} beams from {:.1} deg, {:.2} deg apart, max range {} m, noise sigma {} m",
        s.beams,
        s.angle_min_rad.to_degrees(),
        s.angle_increment_rad.to_degrees(),
        s.range_max_m,
        s.noise_sigma_m
    );
    let n = data.frames.len();
    println!("frames      {n} at {} s ({:.1} s)", h.period_s, n as f64 * h.period_s as f64);
    if n > 0 {
        let stat = |f: &dyn Fn(&mmae_sim::dataset::Frame) -> f64| {
            let (mut lo, mut hi, mut sum) = (f64::INFINITY, f64::NEG_INFINITY, 0.0);
            for fr in &data.frames {
                let v = f(fr);
                (lo, hi, sum) = (lo.min(v), hi.max(v), sum + v);
            }
            (lo, hi, sum / n as f64)
        };
        let (lo, hi, mean) = stat(&|f| f.linear_mps as f64);
        println!("linear      {lo:.3} .. {hi:.3} m/s, mean {mean:.3}");
        let (lo, hi, mean) = stat(&|f| f.angular_rps as f64);
        println!("angular     {lo:.3} .. {hi:.3} rad/s, mean {mean:.3}");
        let (lo, hi, mean) = stat(&|f| f.ranges_m.iter().map(|&r| r as f64).sum::<f64>() / f.ranges_m.len() as f64);
        println!("mean range  {lo:.2} .. {hi:.2} m per scan, mean {mean:.2}");
        println!("time        {:.1} .. {:.1} s", data.frames[0].stamp_s, data.frames[n - 1].stamp_s);
    }
    println!("digest      {}", data.digest());
    match damage {
        None => println!("integrity   ok"),
        Some(e) => println!("integrity   DAMAGED: {e} (the {n} frames before it are readable)"),
    }
    Ok(())
}
