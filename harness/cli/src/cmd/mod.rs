//! One module per `hil` subcommand.
pub mod board;
pub mod calibrate;
pub mod calibrate_port;
pub mod flash;
pub mod gen;
pub mod run;
pub mod sim;
