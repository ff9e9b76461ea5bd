//! One module per subcommand.

pub mod hybas;
pub mod simulate;
