//! Trajectory optimisation under unknown dynamics (GPS's LGC).
