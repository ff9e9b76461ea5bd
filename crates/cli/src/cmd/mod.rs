//! One module per subcommand.

pub mod analyze;
pub mod budget;
pub mod compare;
pub mod compensate;
pub mod excite;
pub mod export;
pub mod hybas;
pub mod hysteresis;
pub mod identify;
pub mod noise;
pub mod reproduce;
pub mod scan;
pub mod shell;
pub mod simulate;
pub mod tune;
