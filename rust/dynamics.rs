//! Rigid-body dynamics of one arm: RNEA, CRBA, the Coriolis matrix, the Slotine-Li regressor.
