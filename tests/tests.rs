//! Integration tests: one binary, a module per purpose.

mod agent_accuracy;
mod simulate;
mod study;
mod vbi_verification;
