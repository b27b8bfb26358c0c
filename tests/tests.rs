//! Integration tests: one binary, a module per purpose.

mod simulate;
mod vbi_verification;
