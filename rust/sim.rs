//! The closed-loop simulation: plant, controller at its own rate, disturbance, logs.
