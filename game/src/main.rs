//! The `game` binary: the demo window by default, and the headless CLI
//! (`render`, `inspect`, `bake`, `compare`, `strip`, `bench`, `make-assets`). `game --help` lists everything.

mod app;
mod asset_scenes;
mod bake;
mod chart;
mod cli;
mod commands;
mod floor_map;
mod incoherent_rays;
mod lookup_bench;
mod metrics;
mod overrides;
mod quality;
mod scaling;
mod strip;
mod table1;
mod tile_texture;
mod timing;

use std::process::ExitCode;

use clap::Parser;

use cli::{BenchCommand, Cli, Command};

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_target(false)
        .init();
    let cli = Cli::parse();
    let result = match cli.command.unwrap_or(Command::Play(cli::PlayArgs::default())) {
        Command::Play(args) => app::run(&args),
        Command::Render(args) => commands::render(&args),
        Command::Inspect { scene } => commands::inspect(&scene),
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
