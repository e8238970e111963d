//! Integration tests of nav-dqn.
#![allow(clippy::unwrap_used)]
