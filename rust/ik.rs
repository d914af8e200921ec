//! Closed-form and numeric inverse kinematics of one arm.
