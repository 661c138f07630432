//! One module per subcommand.

pub mod bench;
pub mod design;
pub mod emulate;
pub mod identify;
pub mod paper;
pub mod regress;
pub mod run;
pub mod sweep;
pub mod view;
