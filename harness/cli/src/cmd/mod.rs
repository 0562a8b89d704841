//! One module per `hil` subcommand.
pub mod board;
pub mod flash;
pub mod gen;
pub mod report;
pub mod run;
pub mod sim;
