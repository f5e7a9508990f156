//! One module per subcommand.

pub mod schema;
pub mod sql;
