//! `hil`: the poda-hil command line. One module per subcommand in `cmd/`.

mod cmd;
mod progress;

use clap::{CommandFactory, Parser, Subcommand};
use std::process::ExitCode;

/// Hardware-in-the-loop test harness for the PODA platform: the firmware
/// of an Arduino Mega 2560 with five I²C sensors, run under simavr against
/// register-level emulated devices and checked frame by frame.
#[derive(Parser)]
#[command(name = "hil", version, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Generate a synthetic vector (MCAP) from a scenario: `hil gen --list`, `hil gen landing-2min`.
    Gen(cmd::gen::Args),
    /// Run the firmware under simavr on a vector (or the built-in hover), check every frame, summarise.
    Run(cmd::run::Args),
    /// A virtual board: the firmware under simavr with its serial line on a pty or a stream.
    #[command(
        after_help = "Examples:\n  hil sim --pty                          # prints the pty path; then: hil board --port <path>\n  hil sim vectors/landing-2min.mcap --pty --speed 0\n  hil sim --uart-out - --duration 10 > stream.bin"
    )]
    Sim(cmd::sim::Args),
    /// Live-check a board (or a virtual one) on a serial port or TCP: decode, check, summarise.
    #[command(
        after_help = "Examples:\n  hil board --port /dev/ttyACM0 --duration 60\n  hil board --tcp 192.168.4.1:23 --json\n  hil board --port /dev/ttyACM0 --inject vectors/landing-2min.mcap"
    )]
    Board(cmd::board::Args),
    /// Record a board's stream as a vector (MCAP) while checking it.
    #[command(
        after_help = "Examples:\n  hil record --port /dev/ttyACM0 --duration 120 -o bench.mcap\n  hil run bench.mcap                      # replay it under simavr, bit for bit"
    )]
    Record(cmd::board::RecordArgs),
    /// Calibrate a board (simulated on a vector, or real over --port): `hil calibrate accel|lidar`.
    #[command(
        after_help = "Examples:\n  hil calibrate accel vectors/six-position.mcap --eeprom board.eeprom\n  hil calibrate lidar vectors/lidar-static.mcap --eeprom board.eeprom\n  hil calibrate accel --port /dev/ttyACM0"
    )]
    Calibrate(cmd::calibrate::Args),
    /// Write the firmware to an Arduino Mega 2560 with avrdude.
    #[command(
        after_help = "Examples:\n  hil flash --port /dev/ttyACM0\n  hil flash --port /dev/ttyACM0 --tick-hz 100 --dry-run"
    )]
    Flash(cmd::flash::Args),
    /// Performance figures (exact cycles and sizes, timed throughput) beside their targets.
    Bench(cmd::bench::Args),
    /// Table 1 and the paper's figures from runs or vectors, the achievable limit, the GVI field map: `hil report vectors/*.mcap -o report/`.
    Report(cmd::report::Args),
    /// Monte-Carlo campaigns: scenarios or vectors at many seeds on every core, checked and tabled: `hil campaign landing-2min --seeds 1..20 -o out/`.
    Campaign(cmd::campaign::Args),
    /// Print a shell completion script: `hil completions bash > ~/.local/share/bash-completion/completions/hil`.
    Completions(cmd::completions::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Gen(args) => cmd::gen::main(args),
        Command::Run(args) => cmd::run::main(args),
        Command::Sim(args) => cmd::sim::main(args),
        Command::Board(args) => cmd::board::main(args),
        Command::Record(args) => cmd::board::main(args.into()),
        Command::Calibrate(args) => cmd::calibrate::main(args),
        Command::Flash(args) => cmd::flash::main(args),
        Command::Bench(args) => cmd::bench::main(args),
        Command::Report(args) => cmd::report::main(args),
        Command::Campaign(args) => cmd::campaign::main(args),
        Command::Completions(args) => cmd::completions::main(args, &mut Cli::command()),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", message(&e));
            ExitCode::from(2)
        }
    }
}

/// The error and its causes on one line, each cause once: a library error
/// that already shows its source (`{path}: {source}`) is not followed by
/// the source again.
fn message(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if out.contains(&text) {
            continue;
        }
        if !out.is_empty() {
            out += ": ";
        }
        out += &text;
    }
    out
}
