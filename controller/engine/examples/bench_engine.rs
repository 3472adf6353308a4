//! Runs the CLI's engine benchmark (`cli/src/cmd/bench_engine.rs`, also `mmae bench engine`)
//! from this crate: `cargo run --release -p mmae-engine --example bench_engine -- --json`.

#[path = "../../../cli/src/cmd/bench_engine.rs"]
mod bench_engine;

use clap::Parser;

#[derive(Parser)]
struct Cli {
    #[command(flatten)]
    args: bench_engine::BenchEngineArgs,
}

fn main() -> anyhow::Result<()> {
    bench_engine::run(Cli::parse().args)
}
