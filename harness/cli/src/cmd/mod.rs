//! One module per `hil` subcommand.
pub mod board;
pub mod run;
pub mod sim;
