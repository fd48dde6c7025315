//! Small self-contained scenes: experiments from the paper that the examples
//! print and the tests check.

pub mod straight_muscle;

pub use straight_muscle::{StraightMuscle, StraightMuscleOutcome, StraightMuscleRun};
