//! Integration tests: one binary, a module per purpose.

mod agent_accuracy;
mod deploy;
mod fuzz_regressions;
mod live;
mod live_tls;
mod replay_bad_input;
mod simulate;
mod study;
mod vbi_verification;
