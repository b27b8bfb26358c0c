//! Integration tests: one binary, a module per purpose.

mod vbi_verification;
