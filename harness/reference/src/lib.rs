//! The bit-exact Rust reference of the PODA estimator.
//!
//! Each module mirrors one file of `firmware/src/estimator/`, function for
//! function, with the same f32 operations in the same order (DESIGN.md §4:
//! no fused multiply-add, no transcendental library calls, literals written
//! as f32 on both sides). Equation numbers are those of Ponte et al.,
//! Electronics 2020. The reference is pure: no I/O, no clock, no allocation
//! in [`Estimator::step`].
//!
//! | firmware file           | module                      |
//! |-------------------------|-----------------------------|
//! | estimator/calib.c       | [`calib`]                   |
//! | estimator/kf1d.c        | [`kf1d`]                    |
//! | estimator/attitude.c    | [`attitude`]                |
//! | estimator/kf6.c         | [`kf6`]                     |
//! | estimator/lidar.c       | [`lidar`]                   |
//! | estimator/trig.c        | [`trig`]                    |
//! | estimator/flight.c      | [`flight`]                  |
//! | estimator/fusion.c      | [`fusion`]                  |
//! | estimator/detect.c      | [`detect`]                  |
//! | estimator/estimator.c   | [`estimator`]               |
//! | config_store.c (config) | [`config_store`]            |
//! | main.c (calibration)    | [`main_calib`]              |
//! | state_frame.c           | [`state_frame`]             |

// The reference mirrors the C line for line, so that a reader can hold the
// two side by side: index loops, `x = x + y` and `!(a > b)` are kept as the
// C writes them (each is the same f32 operation as its idiomatic form).
#![allow(clippy::needless_range_loop, clippy::assign_op_pattern, clippy::neg_cmp_op_on_partial_ord)]

pub mod attitude;
pub mod calib;
pub mod config_store;
pub mod detect;
pub mod estimator;
pub mod flight;
pub mod fusion;
pub mod kf1d;
pub mod kf6;
pub mod lidar;
pub mod main_calib;
pub mod state_frame;
pub mod trig;

pub use estimator::{EstConfig, EstInput, EstState, Estimator, EST_INPUT_DEVICES};
