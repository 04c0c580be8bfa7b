//! `thermodem`: the facade crate. Re-exports [`thermodem_core`]; hosts the workspace's
//! integration tests and benches.
pub use thermodem_core::*;
