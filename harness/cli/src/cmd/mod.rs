//! One module per `hil` subcommand.
pub mod bench;
pub mod board;
pub mod flash;
pub mod gen;
pub mod run;
pub mod sim;
