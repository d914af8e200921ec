//! Desired object trajectories on the free coordinates.
