//! `hil flash`: writes the PODA firmware to an Arduino Mega 2560 through
//! avrdude (the Mega's stk500v2 bootloader: programmer `wiring`, 115200 baud).

use anyhow::{bail, Context, Result};
use poda_runner::firmware;
use std::path::PathBuf;
use std::process::{Command, ExitCode};

#[derive(clap::Args)]
pub struct Args {
    /// The board's serial port (e.g. /dev/ttyACM0).
    #[arg(long, value_name = "DEVICE")]
    port: String,
    /// The firmware to write (default: the PODA firmware at --tick-hz).
    #[arg(long, value_name = "PATH")]
    elf: Option<PathBuf>,
    #[arg(long, default_value_t = 10, value_name = "HZ")]
    tick_hz: u32,
    /// Write the injection build instead (a bare Mega driven by `hil board --inject`).
    #[arg(long)]
    inject: bool,
    /// Print the avrdude command instead of running it.
    #[arg(long)]
    dry_run: bool,
}

pub fn main(args: Args) -> Result<ExitCode> {
    let elf = match (&args.elf, args.inject) {
        (Some(p), _) => p.clone(),
        (None, true) => firmware::inject_elf(),
        (None, false) => {
            firmware::prebuilt(args.tick_hz).with_context(|| format!("no prebuilt firmware at {} Hz", args.tick_hz))?
        }
    };
    let hex = elf.with_extension("hex");
    if !hex.is_file() {
        bail!("{} has no Intel HEX beside it ({}): build it with `make -C firmware`", elf.display(), hex.display());
    }
    let mut cmd = Command::new("avrdude");
    cmd.args(["-p", "atmega2560", "-c", "wiring", "-b", "115200", "-D", "-P", &args.port])
        .arg(format!("-Uflash:w:{}:i", hex.display()));
    if args.dry_run {
        println!("{cmd:?}");
        return Ok(ExitCode::SUCCESS);
    }
    let status = match cmd.status() {
        Ok(s) => s,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            bail!("avrdude is not installed: install it (Debian: `apt-get install avrdude`) and run `hil flash` again")
        }
        Err(e) => return Err(e).context("running avrdude"),
    };
    if !status.success() {
        bail!("avrdude failed ({status}) writing {} to {}", hex.display(), args.port);
    }
    eprintln!("wrote {} to {}", hex.display(), args.port);
    Ok(ExitCode::SUCCESS)
}
