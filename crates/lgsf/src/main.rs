//! `lgsf`: the one binary of the project: `lgsf serve | fit | eval | bench | meta-train`.

mod bench_cmd;
mod config_flags;
mod eval;
mod fit_cmd;
mod meta_train_cmd;
mod serve;

use clap::{Parser, Subcommand};

/// Oriented normals, denoised points and meshes from noisy point clouds (LGSF, ICCV 2025).
#[derive(Parser)]
#[command(name = "lgsf", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the HTTP job service.
    Serve(serve::ServeArgs),
    /// Fit one point cloud and write normals, denoised points and a mesh.
    Fit(fit_cmd::FitArgs),
    /// Evaluate on a PCPNet-layout benchmark and write a markdown + JSON report.
    Eval(eval::EvalArgs),
    /// Speed benchmarks.
    Bench(bench_cmd::BenchArgs),
    /// Learn an initialization of the field from a corpus of clouds (Reptile).
    MetaTrain(meta_train_cmd::MetaTrainArgs),
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Serve(args) => serve::run(args),
        Command::Fit(args) => fit_cmd::run(args),
        Command::Eval(args) => eval::run(args),
        Command::Bench(args) => bench_cmd::run(args),
        Command::MetaTrain(args) => meta_train_cmd::run(args),
    }
}
