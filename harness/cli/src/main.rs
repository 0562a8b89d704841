//! `hil`: the poda-hil command line. One module per subcommand in `cmd/`.

mod cmd;

use clap::{Parser, Subcommand};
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
    /// Run the firmware under simavr on a scenario and summarise the telemetry.
    Run(cmd::run::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run(args) => cmd::run::main(args),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}
