//! One module per subcommand.

pub mod design;
