//! The `game` binary: the demo window by default, and the headless CLI (`render`,
//! `inspect`, `bake`, `compare`, `strip`, `quality`, `bench`, `make-assets`). `main`
//! sets up logging and the thread pool from the global flags, runs the subcommand and
//! turns its error into `error: ...` and exit status 1. `game --help` lists everything.

mod app;
mod asset_scenes;
mod bake;
mod chart;
mod cli;
mod commands;
mod floor_map;
mod incoherent_rays;
mod logging;
mod lookup_bench;
mod metrics;
mod output;
mod overrides;
mod quality;
mod render;
mod scaling;
mod strip;
mod table1;
mod tile_texture;
mod timing;

use std::process::ExitCode;

use clap::Parser;

use cli::{BenchCommand, Cli, Command};

fn main() -> ExitCode {
    let cli = Cli::parse();
    let rust_log = std::env::var("RUST_LOG").ok();
    match logging::filter(cli.verbose, cli.quiet, rust_log.as_deref()) {
        Ok(filter) => logging::init(filter),
        Err(error) => {
            eprintln!("error: {error:#}");
            return ExitCode::from(2);
        }
    }
    if let Some(threads) = cli.threads
        && let Err(error) = rayon::ThreadPoolBuilder::new()
            .num_threads(threads as usize)
            .build_global()
    {
        eprintln!("error: --threads {threads}: {error}");
        return ExitCode::FAILURE;
    }
    let result = match cli.command.unwrap_or(Command::Play(cli::PlayArgs::default())) {
        Command::Play(args) => app::run(&args),
        Command::Render(args) => render::render(&args),
        Command::Inspect(args) => commands::inspect(&args),
        Command::Bake(args) => bake::bake(&args),
        Command::Compare(args) => commands::compare(&args),
        Command::Strip(args) => strip::strip(&args),
        Command::Quality(args) => quality::quality(&args),
        Command::Bench(BenchCommand::Rays(args)) => commands::bench_rays(&args),
        Command::Bench(BenchCommand::Frame(args)) => commands::bench_frame(&args),
        Command::Bench(BenchCommand::Table1(args)) => table1::table1(&args),
        Command::Bench(BenchCommand::Scaling(args)) => scaling::scaling(&args),
        Command::Bench(BenchCommand::Lookup(args)) => lookup_bench::bench_lookup(&args),
        Command::MakeAssets { out_dir, bunny_obj } => {
            asset_scenes::write_asset_scenes(&out_dir, &bunny_obj).map(|paths| {
                for path in paths {
                    println!("wrote {}", path.display());
                }
            })
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error:#}");
            ExitCode::FAILURE
        }
    }
}
