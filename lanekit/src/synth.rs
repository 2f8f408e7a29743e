//! Placeholder: being written (see the lanekit issue).
