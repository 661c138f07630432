//! # render
//!
//! The viewer (issue 5) and headless rendering: PNG plots of runs ([`report`]).

pub mod report;
