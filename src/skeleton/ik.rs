//! Fingertip inverse kinematics on the rapier multibody: the pose whose
//! fingertips reach given points (mocap markers, a VR controller's tracked
//! fingers), within the joint limits.
//!
//! **Method.** Damped least squares (Wampler 1986; Buss 2004) on each
//! digit's chain, with rapier's pieces: the fingertip's position and
//! Jacobian $J$ come from `Multibody::forward_kinematics_single_link` at the
//! current coordinates plus a trial displacement, and the step is rapier's
//! `Multibody::inverse_kinematics_delta_with_jacobian`,
//! $$\Delta q = J^\top (J J^\top + \lambda^2 I)^{-1} e,\qquad e = p^* - p(q),$$
//! with $\lambda$ = [`IkSettings::damping`]. rapier's own
//! `Multibody::inverse_kinematics` loop is not used as it is: it keeps the
//! Jacobian's rotation rows in the least squares even when only the
//! position is constrained (so it also tries to hold the fingertip's
//! orientation, which a finger with 4 joints cannot do at a 3-D target), and
//! it knows no joint limits. Here the rotation rows are zeroed, each step is
//! capped at [`IkSettings::max_step`], the coordinates are clamped to the
//! limits, and a joint at a limit whose gradient $J^\top e$ pushes it
//! further out is held (its column zeroed: an active set), so the others
//! take up the motion.
//!
//! The digits are independent chains on the fixed carpus, so each is solved
//! on its own, from the start pose (the previous frame's, for a stream of
//! targets): the damped step is the smallest change that reaches the
//! target, which keeps a stream of poses continuous. A limit can trap the
//! descent short of a reachable target (a thumb starting with its MCP and IP
//! extended against their limits); a descent that ends short is repeated
//! from the middle, the first and the third quarter of the digit's ranges,
//! and the closest end is kept. A target out of reach ends where the
//! fingertip is closest to it within the limits (the step vanishes there);
//! the report says which digits reached their targets and by how far the
//! others missed. A target that is not finite leaves its digit as it was
//! and is reported unreached.
//!
//! # References
//! - Wampler, C. W. (1986). Manipulator inverse kinematic solutions based on
//!   vector formulations and damped least-squares methods. IEEE SMC 16(1).
//! - Buss, S. R. (2004). Introduction to inverse kinematics with Jacobian
//!   transpose, pseudoinverse and damped least squares methods. UCSD.

use std::fmt;

use nalgebra::{DVector, SVector, Vector3};
use rapier3d_f64::math::Jacobian;
use rapier3d_f64::prelude::*;

use super::anatomy::Digit;
use super::articulation::Articulation;
use super::kinematics::{HandSkeleton, Segment};
use super::pose::{Dof, Pose};

/// A target point for some of the fingertips, in the hand frame, m. A digit
/// without a target keeps its start pose.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FingertipTargets {
    targets: [Option<Vector3<f64>>; 5],
}

fn digit_index(d: Digit) -> usize {
    Digit::ALL.iter().position(|&x| x == d).unwrap_or(0)
}

impl FingertipTargets {
    /// No targets.
    pub fn new() -> Self {
        Self::default()
    }

    /// Targets `digit`'s fingertip at `point` (hand frame, m).
    pub fn set(&mut self, digit: Digit, point: Vector3<f64>) -> &mut Self {
        self.targets[digit_index(digit)] = Some(point);
        self
    }

    /// The target of `digit`, if any.
    pub fn get(&self, digit: Digit) -> Option<Vector3<f64>> {
        self.targets[digit_index(digit)]
    }

    /// The digits with a target and their targets.
    pub fn iter(&self) -> impl Iterator<Item = (Digit, Vector3<f64>)> + '_ {
        Digit::ALL.into_iter().filter_map(|d| Some((d, self.get(d)?)))
    }
}

/// Settings of the solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkSettings {
    /// A fingertip within this distance of its target has reached it, m.
    /// Default 1e-5 (0.01 mm).
    pub tolerance: f64,
    /// The damping λ of the least squares, m (about the smallest lever arm
    /// that still steers the tip). Default 5e-3.
    pub damping: f64,
    /// Largest change of one joint in one iteration, rad. Default 0.2.
    pub max_step: f64,
    /// Iterations per digit at most. Default 200.
    pub max_iterations: usize,
}

impl Default for IkSettings {
    fn default() -> Self {
        Self {
            tolerance: 1e-5,
            damping: 5e-3,
            max_step: 0.2,
            max_iterations: 200,
        }
    }
}

/// How one digit's solve ended.
#[derive(Clone, Debug, PartialEq)]
pub struct DigitIk {
    /// The digit.
    pub digit: Digit,
    /// Its target, m.
    pub target: Vector3<f64>,
    /// Where its fingertip ends, m.
    pub tip: Vector3<f64>,
    /// Iterations taken.
    pub iterations: usize,
    /// Its joints that end at a limit.
    pub at_limits: Vec<Dof>,
}

impl DigitIk {
    /// Distance from the fingertip to the target, m.
    pub fn distance(&self) -> f64 {
        (self.target - self.tip).norm()
    }
}

/// How a fingertip solve ended, per targeted digit.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct IkReport {
    /// One entry per targeted digit, thumb first.
    pub digits: Vec<DigitIk>,
    /// The tolerance the solve used, m.
    pub tolerance: f64,
}

impl IkReport {
    /// The digits whose fingertip ended farther than the tolerance from its target.
    pub fn unreached(&self) -> impl Iterator<Item = &DigitIk> {
        // a non-finite target (never reached) counts too
        self.digits
            .iter()
            .filter(|d| d.distance() > self.tolerance || d.distance().is_nan())
    }

    /// The largest distance from a fingertip to its target, m (0 without targets).
    pub fn max_distance(&self) -> f64 {
        self.digits.iter().map(DigitIk::distance).fold(0.0, f64::max)
    }
}

impl fmt::Display for IkReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let unreached: Vec<String> = self
            .unreached()
            .map(|d| format!("{} {:.2} mm short", d.digit.name(), d.distance() * 1e3))
            .collect();
        if unreached.is_empty() {
            write!(f, "{} fingertip targets reached", self.digits.len())
        } else {
            write!(
                f,
                "{} of {} fingertip targets out of reach ({})",
                unreached.len(),
                self.digits.len(),
                unreached.join(", ")
            )
        }
    }
}

/// The DoFs of `digit` in `skeleton`, proximal first.
fn digit_dofs(skeleton: &HandSkeleton, digit: Digit) -> Vec<Dof> {
    let mut dofs = Vec::new();
    for bone in skeleton.bones.iter().filter(|b| b.digit == Some(digit)) {
        dofs.extend(bone.abduction.map(|(d, _)| d));
        dofs.extend(bone.flexion);
    }
    dofs
}

/// The pose that puts the targeted fingertips at `targets`, starting from
/// `start` (clamped to the limits; the digits without a target keep it),
/// solved on `articulation`'s multibody in `joints` and `bodies` (module
/// docs). The multibody's coordinates are not changed.
pub fn solve(
    skeleton: &HandSkeleton,
    articulation: &Articulation,
    joints: &MultibodyJointSet,
    bodies: &RigidBodySet,
    start: &Pose,
    targets: &FingertipTargets,
    settings: &IkSettings,
) -> (Pose, IkReport) {
    let (mut pose, _) = start.clamped();
    let mut report = IkReport {
        digits: Vec::new(),
        tolerance: settings.tolerance,
    };
    let current = articulation.coordinates(joints);
    for (digit, target) in targets.iter() {
        let Some(tip_bone) = skeleton.find(Some(digit), Segment::Distal).map(|b| b.id.0 as usize) else {
            continue;
        };
        let Some(multibody) = articulation
            .tip_link(tip_bone)
            .and_then(|id| joints.get_multibody(id.multibody))
        else {
            continue;
        };
        // each DoF's place in the generalized vector
        let dofs: Vec<(Dof, usize)> = digit_dofs(skeleton, digit)
            .into_iter()
            .filter_map(|d| {
                let id = articulation.dof_link(d)?;
                Some((d, multibody.link(id.id)?.assembly_id()))
            })
            .collect();
        if !target.iter().all(|v| v.is_finite()) {
            // nothing to aim at: the digit keeps its start pose, reported unreached
            let tip = articulation
                .tip_position(tip_bone, joints, bodies, None, None)
                .unwrap_or_else(Vector3::zeros);
            report.digits.push(DigitIk {
                digit,
                target,
                tip,
                iterations: 0,
                at_limits: Vec::new(),
            });
            continue;
        }
        let chain = Chain {
            articulation,
            joints,
            bodies,
            tip_bone,
            target,
            dofs: &dofs,
            current: &current,
            n: multibody.ndofs(),
        };
        // from the start pose; if that ends short, from spread starting
        // points in the digit's range too (a limit can trap the descent: a
        // thumb whose MCP and IP start extended at their limits), keeping the
        // closest
        let Some(mut best) = chain.descend(&pose, settings) else {
            continue;
        };
        for fraction in RESTARTS {
            if best.distance <= settings.tolerance {
                break;
            }
            let mut seed = pose;
            for &(d, _) in &dofs {
                let (lo, hi) = d.limits();
                seed.set(d, lo + fraction * (hi - lo));
            }
            let Some(tried) = chain.descend(&seed, settings) else {
                continue;
            };
            if tried.distance < best.distance - 1e-12 {
                best = Descent {
                    iterations: best.iterations + tried.iterations,
                    ..tried
                };
            } else {
                best.iterations += tried.iterations;
            }
        }
        let mut at_limits = Vec::new();
        for &(d, _) in &dofs {
            let (lo, hi) = d.limits();
            let q = best.pose.get(d);
            pose.set(d, q);
            if q <= lo || q >= hi {
                at_limits.push(d);
            }
        }
        let (tip, iterations) = (best.tip, best.iterations);
        report.digits.push(DigitIk {
            digit,
            target,
            tip,
            iterations,
            at_limits,
        });
    }
    (pose, report)
}

/// Where in each DoF's range the restarts begin (a fraction of the range).
const RESTARTS: [f64; 3] = [0.5, 0.25, 0.75];

/// One digit's chain and its target.
struct Chain<'a> {
    articulation: &'a Articulation,
    joints: &'a MultibodyJointSet,
    bodies: &'a RigidBodySet,
    tip_bone: usize,
    target: Vector3<f64>,
    /// The digit's DoFs and their places in the generalized vector.
    dofs: &'a [(Dof, usize)],
    /// The multibody's coordinates (the displacements are relative to them).
    current: &'a Pose,
    /// The multibody's number of generalized coordinates.
    n: usize,
}

/// Where one descent ended.
struct Descent {
    pose: Pose,
    tip: Vector3<f64>,
    distance: f64,
    iterations: usize,
}

impl Chain<'_> {
    fn tip(&self, displacement: &DVector<f64>, jacobian: Option<&mut Jacobian<f64>>) -> Option<Vector3<f64>> {
        self.articulation.tip_position(
            self.tip_bone,
            self.joints,
            self.bodies,
            Some(displacement.as_slice()),
            jacobian,
        )
    }

    /// Damped least squares with the limits' active set from `from` (module docs).
    fn descend(&self, from: &Pose, settings: &IkSettings) -> Option<Descent> {
        let mut displacement = DVector::zeros(self.n);
        for &(d, a) in self.dofs {
            let (lo, hi) = d.limits();
            displacement[a] = from.get(d).clamp(lo, hi) - self.current.get(d);
        }
        let mut jacobian = Jacobian::zeros(0);
        let mut iterations = 0;
        while iterations < settings.max_iterations {
            let Some(tip) = self.tip(&displacement, Some(&mut jacobian)) else {
                break;
            };
            let error = self.target - tip;
            if error.norm() <= settings.tolerance {
                break;
            }
            iterations += 1;
            // position only: no rotation rows
            jacobian.rows_mut(3, 3).fill(0.0);
            // hold the joints a limit stops (the active set)
            for &(d, a) in self.dofs {
                let (lo, hi) = d.limits();
                let q = self.current.get(d) + displacement[a];
                let push = jacobian.fixed_view::<3, 1>(0, a).dot(&error);
                if (q <= lo && push < 0.0) || (q >= hi && push > 0.0) {
                    jacobian.column_mut(a).fill(0.0);
                }
            }
            let delta = SVector::<f64, 6>::new(error.x, error.y, error.z, 0.0, 0.0, 0.0);
            let mut step = DVector::zeros(self.n);
            Multibody::inverse_kinematics_delta_with_jacobian(&jacobian, &delta, settings.damping, &mut step);
            let largest = step.amax();
            if largest > settings.max_step {
                step *= settings.max_step / largest;
            }
            let mut moved = 0.0f64;
            for &(d, a) in self.dofs {
                let (lo, hi) = d.limits();
                let before = displacement[a];
                let q = (self.current.get(d) + before + step[a]).clamp(lo, hi);
                displacement[a] = q - self.current.get(d);
                moved = moved.max((displacement[a] - before).abs());
            }
            // a fixed point within the limits: the closest this descent gets
            if moved < 1e-12 {
                break;
            }
        }
        let tip = self.tip(&displacement, None)?;
        let mut pose = *from;
        for &(d, a) in self.dofs {
            pose.set(d, self.current.get(d) + displacement[a]);
        }
        Some(Descent {
            pose,
            tip,
            distance: (self.target - tip).norm(),
            iterations,
        })
    }
}
