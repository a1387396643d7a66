//! `lgsf bench step`: time one training step of the four reference network sizes.

use lgsf_fit::bench::time_step;

/// Arguments of `lgsf bench`.
#[derive(clap::Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    what: BenchWhat,
}

#[derive(clap::Subcommand)]
enum BenchWhat {
    /// One training step (5,000 queries + 2,500 raw points, as ../shared/bench/torch_step.py).
    Step {
        /// Threads.
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// Timed steps per size (after 2 warm-up steps); the median is reported.
        #[arg(long, default_value_t = 5)]
        steps: usize,
        /// Queries per step.
        #[arg(long, default_value_t = 5_000)]
        queries: usize,
        /// Raw points per step.
        #[arg(long, default_value_t = 2_500)]
        points: usize,
        /// Also print the table as JSON lines.
        #[arg(long)]
        json: bool,
    },
}

/// Runs `lgsf bench`.
pub fn run(args: BenchArgs) -> anyhow::Result<()> {
    let BenchWhat::Step { threads, steps, queries, points, json } = args.what;
    anyhow::ensure!(steps >= 1, "--steps must be at least 1");
    println!("one LGSF training step, {queries} queries + {points} raw points, {threads} threads, median of {steps}");
    println!("| network | params | median ms | min ms | GFLOP/step | GFLOP/s |");
    println!("|---|---|---|---|---|---|");
    for (hidden, width) in [(8, 256), (8, 128), (4, 256), (4, 128)] {
        let t = time_step(hidden, width, queries, points, steps, threads);
        println!("| {hidden}x{width} | {} | {:.1} | {:.1} | {:.2} | {:.1} |", t.params, t.median_ms, t.min_ms, t.gflop, t.gflop / t.median_ms * 1e3);
        if json {
            println!("{}", serde_json::to_string(&t)?);
        }
    }
    Ok(())
}
