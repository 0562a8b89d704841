//! `hil completions <shell>`: a completion script for the shell (clap_complete).

use anyhow::Result;
use std::process::ExitCode;

#[derive(clap::Args)]
#[command(after_help = "Examples:
  hil completions bash > ~/.local/share/bash-completion/completions/hil
  hil completions zsh > ~/.zfunc/_hil
  hil completions fish > ~/.config/fish/completions/hil.fish")]
pub struct Args {
    /// The shell to complete in.
    #[arg(value_enum)]
    shell: clap_complete::Shell,
}

pub fn main(args: Args, cli: &mut clap::Command) -> Result<ExitCode> {
    let name = cli.get_name().to_string();
    clap_complete::generate(args.shell, cli, name, &mut std::io::stdout());
    Ok(ExitCode::SUCCESS)
}
