//! One module per subcommand.

pub mod design;
pub mod identify;
pub mod paper;
pub mod regress;
pub mod run;
