//! The rigid payload: its model, Newton-Euler dynamics in object-pose coordinates and its regressor.
