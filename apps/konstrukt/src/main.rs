//! The `konstrukt` binary: glue between the command line, the editor window and the
//! library crates. `main` only turns `run`'s error into a message and an exit code.

mod bench;
mod browse;
mod cli;
mod demo;
mod inspect;
mod instructions;
mod library;
mod memory;
mod output;
mod parts;
mod raster_cmds;
mod scene_cmds;
mod steps_cmds;
mod trace_cmds;
mod window;

use anyhow::Result;
use clap::Parser;
use cli::{BenchTask, Cli, Command, Mode};
use std::process::ExitCode;

fn main() -> ExitCode {
    match run() {
        Ok(code) => code,
        Err(err) => {
            // One line: the chain of causes joined, the first naming the file.
            let msg = format!("{err:#}").replace('\n', " ");
            eprintln!("konstrukt: {msg}");
            ExitCode::from(1)
        }
    }
}

fn run() -> Result<ExitCode> {
    let cli = Cli::parse();
    library::choose(cli.ldraw.clone());
    match cli.command {
        None => {
            return window::run(window::Startup {
                scene: cli.scene,
                demo: cli.demo,
            });
        }
        Some(Command::Inspect { file }) => inspect::run(&file)?,
        Some(Command::Render(args)) => match args.mode {
            Mode::Raster => raster_cmds::render(&args)?,
            Mode::Trace => trace_cmds::render(&args)?,
        },
        Some(Command::Bench(args)) => match args.task {
            BenchTask::Raster => raster_cmds::bench(&args)?,
            BenchTask::Trace => trace_cmds::bench(&args)?,
            BenchTask::Phantoms => scene_cmds::bench_phantoms(&args)?,
        },
        Some(Command::Parts(args)) => browse::run(&args)?,
        Some(Command::New { output }) => scene_cmds::new(&output)?,
        Some(Command::Phantoms(args)) => scene_cmds::phantoms(&args)?,
        Some(Command::Place(args)) => scene_cmds::place(&args)?,
        Some(Command::Check { scene }) => scene_cmds::check(&scene)?,
        Some(Command::Export { scene, output }) => scene_cmds::export(&scene, &output)?,
        Some(Command::Steps(args)) => steps_cmds::steps(&args)?,
        Some(Command::Instructions(args)) => instructions::run(&args)?,
    }
    Ok(ExitCode::SUCCESS)
}

/// Runs `f` on a rayon pool of `threads` workers (all cores when `None`), and returns
/// the number of workers with its result.
pub fn with_threads<T: Send>(
    threads: Option<u32>,
    f: impl FnOnce() -> T + Send,
) -> Result<(usize, T)> {
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        builder = builder.num_threads(n as usize);
    }
    let pool = builder.build()?;
    let n = pool.current_num_threads();
    Ok((n, pool.install(f)))
}
