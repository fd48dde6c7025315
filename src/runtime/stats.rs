//! A summary of many steps' statistics: median and maximum step time and
//! Newton iterations, and the counters summed over the frames (what the
//! animation example and `handsim play` print at the end).

use std::fmt;

use super::{StepSeconds, StepStats};

/// Statistics over a run of frames.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StatsSummary {
    /// Frames summarized.
    pub frames: usize,
    /// Median and maximum wall-clock time of a whole step, s.
    pub step_seconds: (f64, f64),
    /// Median and maximum time of the Newton solve alone, s.
    pub solve_seconds: (f64, f64),
    /// Median and maximum Newton iterations of a frame.
    pub iterations: (usize, usize),
    /// Newton iterations over all frames.
    pub total_iterations: usize,
    /// Numeric Cholesky factorizations over all frames (every attempt).
    pub total_factorizations: usize,
    /// PCG iterations over all frames (factor reuse).
    pub total_cg_iterations: usize,
    /// Chord steps over all frames (counted in `total_iterations` too).
    pub total_chord_steps: usize,
    /// Failed frames: the solve did not reach the tolerance or left
    /// inverted tets ([`StepStats::converged`] false).
    pub not_converged: usize,
    /// Of those, frames that ended with inverted tets.
    pub inverted_frames: usize,
    /// Largest final relative residual of a frame.
    pub max_residual: f64,
    /// Clamped strains summed over the frames, and the most in one frame.
    pub clamped_strains: (usize, usize),
    /// Frames with at least one joint clamped to its limits.
    pub clamped_joint_frames: usize,
    /// Line-search stalls over all frames.
    pub line_search_stalls: usize,
    /// Most inverted tets after a frame's solve.
    pub max_inverted_tets: usize,
    /// Frames whose pose change was subdivided ([`StepStats::substeps`] > 1),
    /// and the most substeps of a frame.
    pub substeps: (usize, usize),
    /// Most skin points pressed against other skin after a frame's solve.
    pub max_skin_contacts: usize,
    /// Most skin points pressed against the objects after a frame's solve.
    pub max_object_contacts: usize,
    /// The deepest skin point inside an object after a frame's solve, m.
    pub max_object_depth: f64,
    /// Every stage's time summed over the frames (where the time goes).
    pub seconds: StepSeconds,
}

fn median_max<T: Copy + PartialOrd + Default>(mut v: Vec<T>) -> (T, T) {
    if v.is_empty() {
        return (T::default(), T::default());
    }
    v.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
    // the lower median for an even count (an element of the data)
    (v[(v.len() - 1) / 2], v[v.len() - 1])
}

impl StatsSummary {
    /// Whether any frame failed (not converged, or inverted tets).
    pub fn any_failed(&self) -> bool {
        self.not_converged > 0
    }

    /// Summarizes `stats` (one per frame).
    pub fn new(stats: &[StepStats]) -> Self {
        let sum = |f: fn(&StepStats) -> usize| stats.iter().map(f).sum::<usize>();
        Self {
            frames: stats.len(),
            step_seconds: median_max(stats.iter().map(|s| s.seconds.total).collect()),
            solve_seconds: median_max(stats.iter().map(|s| s.seconds.solve.total).collect()),
            iterations: median_max(stats.iter().map(|s| s.newton_iterations).collect()),
            total_iterations: sum(|s| s.newton_iterations),
            total_factorizations: sum(|s| s.factorizations),
            total_cg_iterations: sum(|s| s.cg_iterations),
            total_chord_steps: sum(|s| s.chord_steps),
            not_converged: stats.iter().filter(|s| !s.converged).count(),
            inverted_frames: stats.iter().filter(|s| s.inverted_tets > 0).count(),
            max_residual: stats.iter().map(|s| s.residual).fold(0.0, f64::max),
            clamped_strains: (
                sum(|s| s.clamped_strains),
                stats.iter().map(|s| s.clamped_strains).max().unwrap_or(0),
            ),
            clamped_joint_frames: stats.iter().filter(|s| s.clamped_joints > 0).count(),
            line_search_stalls: sum(|s| s.line_search_stalls),
            max_inverted_tets: stats.iter().map(|s| s.inverted_tets).max().unwrap_or(0),
            substeps: (
                stats.iter().filter(|s| s.substeps > 1).count(),
                stats.iter().map(|s| s.substeps).max().unwrap_or(0),
            ),
            max_skin_contacts: stats.iter().map(|s| s.skin_contacts).max().unwrap_or(0),
            max_object_contacts: stats.iter().map(|s| s.object_contacts).max().unwrap_or(0),
            max_object_depth: stats.iter().map(|s| s.object_depth).fold(0.0, f64::max),
            seconds: stats.iter().fold(StepSeconds::default(), |mut a, s| {
                a += s.seconds;
                a
            }),
        }
    }
}

impl fmt::Display for StatsSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "{} frames", self.frames)?;
        writeln!(
            f,
            "  step time     median {:7.1} ms, max {:7.1} ms (Newton solve: median {:.1} ms, max {:.1} ms)",
            self.step_seconds.0 * 1e3,
            self.step_seconds.1 * 1e3,
            self.solve_seconds.0 * 1e3,
            self.solve_seconds.1 * 1e3
        )?;
        writeln!(
            f,
            "  Newton        median {} iterations, max {}, total {}; {} failed frames ({} ending with inverted tets; largest residual {:.2e})",
            self.iterations.0,
            self.iterations.1,
            self.total_iterations,
            self.not_converged,
            self.inverted_frames,
            self.max_residual
        )?;
        writeln!(
            f,
            "  linear solves {} Cholesky factorizations, {} PCG iterations; {} of the Newton iterations chord steps (kept factor, no Hessian)",
            self.total_factorizations, self.total_cg_iterations, self.total_chord_steps
        )?;
        let (t, n) = (&self.seconds, &self.seconds.solve);
        let other_solve = n.total - n.assembly - n.factorization - n.solve - n.line_search;
        writeln!(
            f,
            "  time split    {:.2} s: Newton {:.2} s (assembly {:.2}, factorization {:.2}, triangular/PCG solves {:.2}, line search {:.2}, seats/contact/other {:.2}), strains {:.2}, bones + warm start {:.2}, frame {:.2}",
            t.total,
            n.total,
            n.assembly,
            n.factorization,
            n.solve,
            n.line_search,
            other_solve,
            t.strains,
            t.bones,
            t.frame
        )?;
        write!(
            f,
            "  counters      clamped strains {} (at most {} in a frame), frames with clamped joints {}, line-search stalls {}, inverted tets at most {}, frames in pose substeps {} (at most {}), skin points in self-contact at most {}",
            self.clamped_strains.0,
            self.clamped_strains.1,
            self.clamped_joint_frames,
            self.line_search_stalls,
            self.max_inverted_tets,
            self.substeps.0,
            self.substeps.1,
            self.max_skin_contacts
        )?;
        if self.max_object_contacts > 0 {
            write!(
                f,
                "\n  objects       skin points on objects at most {}, deepest skin point inside an object {:.3} mm",
                self.max_object_contacts,
                self.max_object_depth * 1e3
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::NewtonReport;

    #[test]
    fn a_solve_that_leaves_inverted_tets_is_a_failed_frame() {
        let solved = |inverted_tets| NewtonReport {
            converged: true,
            residual: 1e-6,
            inverted_tets,
            ..NewtonReport::default()
        };
        let good = StepStats::from_report(0, 0.0, &solved(0));
        let inverted = StepStats::from_report(1, 0.1, &solved(3));
        assert!(good.converged);
        assert!(
            !inverted.converged,
            "a small residual with 3 inverted tets is not converged"
        );
        let summary = StatsSummary::new(&[good, inverted]);
        assert_eq!((summary.not_converged, summary.inverted_frames), (1, 1));
        assert!(summary.any_failed());
        assert!(
            summary
                .to_string()
                .contains("1 failed frames (1 ending with inverted tets")
        );
        assert!(!StatsSummary::new(&[good]).any_failed());
    }
}
