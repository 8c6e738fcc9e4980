//! Integration tests of the sweep engine, with a real but simple scenario runner
//! ([`runner::TestRunner`]) that tests the engine, not the physics.

mod bad_input;
mod cli;
mod fixture;
mod local;
mod resume;
mod runner;
mod set;
mod shard;
mod shipped;
mod worker;
