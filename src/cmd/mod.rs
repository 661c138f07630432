//! One module per subcommand.

pub mod design;
pub mod identify;
pub mod run;
