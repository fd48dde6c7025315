//! Poses from fingertip targets: a [`PoseSource`] that solves the
//! skeleton's fingertip inverse kinematics ([`crate::skeleton::ik`]) at every
//! step, for a stream of targets such as mocap markers or a VR controller's
//! tracked fingers.

use super::PoseSource;
use crate::skeleton::{FingertipTargets, HandSkeleton, IkReport, IkSettings, Pose, Skeleton};

/// A pose source that reaches `targets(t)` with the fingertips: each pose is
/// solved from the previous one, so a continuous stream of targets gives a
/// continuous stream of poses. It keeps its own rapier multibody of the
/// skeleton (the runtime's follows the pose it returns).
pub struct FingertipSource<F> {
    skeleton: Skeleton,
    targets: F,
    settings: IkSettings,
    last: Option<IkReport>,
}

impl<F: FnMut(f64) -> FingertipTargets + Send> FingertipSource<F> {
    /// Targets from `targets` (time, s → targets in the hand frame, m) for
    /// the hand `skeleton`, starting from the neutral pose.
    pub fn new(skeleton: &HandSkeleton, targets: F) -> Self {
        Self {
            skeleton: Skeleton::new(skeleton.clone()),
            targets,
            settings: IkSettings::default(),
            last: None,
        }
    }

    /// The same with other solver settings.
    pub fn with_settings(mut self, settings: IkSettings) -> Self {
        self.settings = settings;
        self
    }

    /// How the last pose's solve ended (`None` before the first).
    pub fn last_report(&self) -> Option<&IkReport> {
        self.last.as_ref()
    }
}

impl<F: FnMut(f64) -> FingertipTargets + Send> PoseSource for FingertipSource<F> {
    fn pose_at(&mut self, time: f64) -> Pose {
        let targets = (self.targets)(time);
        let (pose, report) = self.skeleton.solve_fingertips(&targets, &self.settings);
        self.skeleton.set_pose(&pose);
        self.last = Some(report);
        pose
    }
}
