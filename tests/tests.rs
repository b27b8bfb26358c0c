//! Integration tests: one binary, a module per purpose.

mod agent_accuracy;
mod live;
mod simulate;
mod vbi_verification;
