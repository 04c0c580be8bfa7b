//! Parallel work that gives the same bits for any thread count: the chunked loops
//! ([`chunks`]).

pub(crate) mod chunks;
