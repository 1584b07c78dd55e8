//! `nao-camcal`: parses the arguments and runs one subcommand.

mod bin_cli;

use bin_cli::calibrate::{usage_error, CalibrateArgs, LinesArgs};
use bin_cli::daemon::{DemoArgs, DoctorArgs, JointsArgs, RunArgs, SimArgs, TriggerArgs};
use bin_cli::render::RenderArgs;
use clap::{ArgAction, Parser, Subcommand};
use nao_camcal::cli::{init_logging, run_calibrate};
use nao_camcal::daemon::cli as daemon;
use nao_camcal::sim::run_render;
use std::process::ExitCode;

/// Calibrates the NAO V6 upper camera from the white lines of an SPL field.
#[derive(Debug, Parser)]
#[command(name = "nao-camcal", version, about)]
struct Cli {
    /// More log output on stderr (-v info, -vv debug, -vvv trace); RUST_LOG overrides.
    #[arg(short, long, action = ArgAction::Count, global = true)]
    verbose: u8,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Measure the camera offset from the frames and poses of a scene file.
    Calibrate(CalibrateArgs),
    /// Find the line edges in recorded frames without a pose (overlays with --debug-dir).
    Lines(LinesArgs),
    /// Render scenes with a hidden, known offset (frames, scene.toml, truth.toml).
    Render(RenderArgs),
    /// Run the on-robot service: wait for the calibration gesture, calibrate, write offsets.
    Run(RunArgs),
    /// Ask the running service to calibrate now.
    Trigger(TriggerArgs),
    /// Print one fresh sample from the joint memory.
    Joints(JointsArgs),
    /// Check what a calibration needs: config, camera, joints, output, unit.
    Doctor(DoctorArgs),
    /// Play a simulated robot: joint memory, gesture, head motion and rendered frames.
    Sim(SimArgs),
    /// The simulated robot and the service together, end to end: true against measured.
    Demo(DemoArgs),
    /// Time each stage and the whole calibration on rendered frames.
    Bench {
        /// Repetitions per measurement (the median is printed).
        #[arg(long, default_value_t = 15)]
        runs: usize,
    },
}

/// Gives SIGPIPE back its default action, which Rust's start-up sets to "ignore": a command
/// whose reader went away (`nao-camcal lines X.png | head -0`) then ends at its next write as
/// `cat` or `grep` do, killed by SIGPIPE without a word (the shell shows 141 = 128 + 13, and
/// `set -o pipefail` sees it), instead of a panic in `println!` ("failed printing to stdout:
/// Broken pipe"). Only for the commands that print and end: `run`, `sim` and `demo` serve
/// sockets whose peers come and go, where a write to a gone peer must stay an EPIPE error,
/// not the end of the service. (The trigger client sends with MSG_NOSIGNAL for the same
/// reason.)
fn end_quietly_on_a_closed_stdout() {
    // SAFETY: setting a signal's disposition to its default has no preconditions; no handler
    // of ours is installed for SIGPIPE.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return usage_error(e),
    };
    // The service and the demo log one line per step (to the journal when there is one).
    let service = matches!(
        cli.command,
        Command::Run(_) | Command::Demo(_) | Command::Sim(_)
    );
    if !service {
        init_logging(cli.verbose);
        end_quietly_on_a_closed_stdout();
    }
    match cli.command {
        Command::Calibrate(args) => run_calibrate(&args.options()),
        Command::Lines(args) => {
            nao_camcal::inspect::run_lines(&args.frames, args.debug_dir.as_deref())
        }
        Command::Run(args) => daemon::run(args.config.as_deref(), args.standalone, cli.verbose),
        Command::Trigger(args) => daemon::trigger(args.config.as_deref()),
        Command::Joints(args) => daemon::joints(&args.options()),
        Command::Doctor(args) => daemon::doctor(args.config.as_deref()),
        Command::Sim(args) => daemon::sim(&args.options(), cli.verbose),
        Command::Demo(args) => daemon::demo(&args.options(), cli.verbose),
        Command::Bench { runs } => match nao_camcal::bench::run(runs.max(1)) {
            Ok(report) => {
                print!("{report}");
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(1)
            }
        },
        Command::Render(args) => match run_render(&args.job()) {
            Ok(scenes) => {
                for scene in scenes {
                    println!("{}", scene.display());
                }
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(2)
            }
        },
    }
}
