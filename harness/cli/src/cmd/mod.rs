//! One module per `hil` subcommand.
pub mod run;
