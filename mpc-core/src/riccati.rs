//! Placeholder: being written (see the mpc-core issue).
