//! Controller-loop simulation.
