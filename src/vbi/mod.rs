//! VBI solver
