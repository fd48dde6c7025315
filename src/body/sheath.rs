//! Tendon sheath paths that bend smoothly around the joints.
//!
//! A tendon group's rest centreline (insertion to wrist, each point with the
//! bone whose sheath holds it) is resampled every [`PATH_SPACING`] metres; each
//! point moves rigidly with its bone. At a joint between a proximal bone $P$
//! and a distal bone $D$, turned from rest by the rotation $R$ (angle
//! $\theta$ about the unit axis $e$ through the joint centre $c$), the two
//! rigid pieces would meet in a corner (and, on the flexion side, overlap).
//! The posed path replaces the corner by a circular **fillet** of radius
//! $\rho$, the way a tendon wraps around a pulley or the volar plate. With the
//! rest path near the joint the line $B + s\,a$ ($a \perp e$ its direction, $B$
//! the point beside $c$, $r$ its signed offset from the joint axis along
//! $n = e \times a$: positive on the side the joint flexes toward), the two
//! posed lines cross at $X = B - a\,r \tan(\theta/2)$; the fillet touches the
//! proximal line at $s_p = -(r + \rho)\tan(\theta/2)$ and the distal line at
//! $s_d = -s_p$ (rest arc length from $B$), and turns by $\theta$ about
//! $O = X + \rho\,\hat b / \cos(\theta/2)$, $\hat b \propto R a - a$.
//! Rest points between $s_p$ and $s_d$ are left out of the posed path.
//!
//! On the flexion side ($r > 0$) the path shortens by
//! $2 r \tan(\theta/2) + \rho\,(2\tan(\theta/2) - \theta)$, which is
//! $r\,\Delta\theta$ for small angles: $r$ is the tendon's moment arm. On the
//! extension side ($r < 0$) the fillet radius is at least $|r|$, so the path
//! wraps the circle of radius $|r|$ about the joint axis and lengthens by
//! $|r|\,\theta$. A minimum radius $\rho$ of twice the tendon radius keeps a
//! flexed joint from kinking the tendon and inverting its tets.

use nalgebra::{Isometry3, Point3, Unit, UnitQuaternion, Vector3};

use crate::skeleton::{BoneId, HandSkeleton};

/// Spacing of the resampled sheath path, m.
pub const PATH_SPACING: f64 = 1e-3;

/// The bone that holds a tendon past the wrist: the carpals (the root). The
/// retinacula over the wrist and the forearm beyond it keep a tendon on its
/// line there while it slides in and out; left free, 30 mm of tendon past the
/// wrist swung like a cantilever, a soft mode along which a solve could stop
/// 0.4 mm from its equilibrium.
pub const WRIST_SHEATH: BoneId = BoneId(0);

/// Every how many path points [`PosedPath::nearest`] looks for its first guess.
const COARSE: usize = 8;

/// Joint rotations below this angle (rad) leave the corner as it is.
const MIN_ANGLE: f64 = 1e-4;

/// A joint that a sheath path crosses.
#[derive(Clone, Copy, Debug, PartialEq)]
struct PathJoint {
    proximal: BoneId,
    distal: BoneId,
    /// Rest joint centre, m.
    centre: Vector3<f64>,
    /// Rest path point nearest the joint centre, and the path direction there (toward the insertion).
    near: Vector3<f64>,
    direction: Vector3<f64>,
}

/// The posed path: points and the rotation each point's neighbourhood followed.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PosedPath {
    /// Points, insertion first, m.
    pub points: Vec<Vector3<f64>>,
    /// Rotation from rest at each point.
    pub rotations: Vec<UnitQuaternion<f64>>,
    /// Arc length from the first point to each point, m (filled by
    /// [`SheathPath::posed`]; [`Self::nearest`] prunes with it).
    arc: Vec<f64>,
}

impl PosedPath {
    /// The path's length, m: a tendon of fixed length held on it slides by
    /// the change of this length (its excursion).
    pub fn length(&self) -> f64 {
        self.arc.last().copied().unwrap_or(0.0)
    }

    /// The segment nearest `p`: its index, the closest point on it and the
    /// distance (the first such segment on ties).
    ///
    /// A walk along the path that skips what cannot be nearer: every point
    /// of segment $j \ge i$ is within arc length $L_{j+1} - L_i$ of point
    /// $P_i$, so its distance from `p` is at least
    /// $|p - P_i| - (L_{j+1} - L_i)$, and the segments for which that exceeds
    /// the best distance so far are passed over (a galloping search on the
    /// arc lengths). The best starts from the segments at the nearest of
    /// every 8th point. The result is that of visiting every
    /// segment (tested); on the hand's 1 mm paths, far from the joint a
    /// vertex sits at, most are skipped.
    pub fn nearest(&self, p: &Vector3<f64>) -> Option<(usize, Vector3<f64>, f64)> {
        let n = self.points.len();
        if n < 2 {
            return None;
        }
        if self.arc.len() != n {
            return self.nearest_by_all(p);
        }
        let segment = |i: usize| {
            let c = closest_on_segment(p, &self.points[i], &self.points[i + 1]);
            (i, c, (p - c).norm())
        };
        // earlier wins ties, as when visiting every segment in order
        let better =
            |a: &(usize, Vector3<f64>, f64), b: &(usize, Vector3<f64>, f64)| a.2 < b.2 || (a.2 == b.2 && a.0 < b.0);
        // a first guess from every COARSE-th point, so that the walk can skip
        let k = (0..n)
            .step_by(COARSE)
            .min_by(|&a, &b| {
                (p - self.points[a])
                    .norm_squared()
                    .total_cmp(&(p - self.points[b]).norm_squared())
            })
            .unwrap_or(0);
        let mut best = segment(k.min(n - 2));
        if k > 0 {
            let before = segment(k - 1);
            if better(&before, &best) {
                best = before;
            }
        }
        let mut i = 0;
        while i + 1 < n {
            // segments j >= i with arc[j + 1] < reach are all farther than the best
            let reach = self.arc[i] + (p - self.points[i]).norm() - best.2 - 1e-12;
            if reach > self.arc[i + 1] {
                // the first point past the reach, by galloping then bisecting
                let (mut lo, mut step) = (i + 1, 1);
                while lo + step < n && self.arc[lo + step] < reach {
                    lo += step;
                    step *= 2;
                }
                let hi = (lo + step).min(n);
                let k = lo + self.arc[lo..hi].partition_point(|&a| a < reach);
                // segments i..k - 1 are skipped: go on from point k - 1
                i = k - 1;
                continue;
            }
            let cand = segment(i);
            if better(&cand, &best) {
                best = cand;
            }
            i += 1;
        }
        Some(best)
    }

    /// [`Self::nearest`] by visiting every segment.
    fn nearest_by_all(&self, p: &Vector3<f64>) -> Option<(usize, Vector3<f64>, f64)> {
        self.points
            .windows(2)
            .enumerate()
            .map(|(i, w)| {
                let c = closest_on_segment(p, &w[0], &w[1]);
                (i, c, (p - c).norm())
            })
            .fold(None, |best: Option<(usize, Vector3<f64>, f64)>, cand| match best {
                Some(b) if b.2 <= cand.2 => Some(b),
                _ => Some(cand),
            })
    }

    /// Unit direction of segment `i`.
    pub fn direction(&self, i: usize) -> Vector3<f64> {
        (self.points[i + 1] - self.points[i]).normalize()
    }

    /// Unit tangent at point `i`: the mean of its segments' directions.
    fn tangent(&self, i: usize) -> Vector3<f64> {
        let n = self.points.len();
        let before = if i > 0 { self.direction(i - 1) } else { Vector3::zeros() };
        let after = if i + 1 < n { self.direction(i) } else { Vector3::zeros() };
        (before + after).try_normalize(1e-12).unwrap_or(after)
    }

    /// Where a vertex at `p` with rest offset `offset` from the path sits in
    /// the sheath: the nearest point of the path plus the offset turned by the
    /// path's rotation there, and the sliding direction. Rotation and tangent
    /// are interpolated along the nearest segment, so that the seat moves
    /// continuously with `p` (a seat that jumped at segment ends would make the
    /// per-step re-seating of [`super::HandBody::solve`] cycle).
    pub fn seat(&self, p: &Vector3<f64>, offset: &Vector3<f64>) -> Option<(Vector3<f64>, Vector3<f64>)> {
        let (i, c, _) = self.nearest(p)?;
        let (a, b) = (self.points[i], self.points[i + 1]);
        let t = ((c - a).norm() / (b - a).norm().max(f64::MIN_POSITIVE)).clamp(0.0, 1.0);
        let rotation = self.rotations[i]
            .try_slerp(&self.rotations[i + 1], t, 1e-9)
            .unwrap_or(self.rotations[i]);
        let tangent = (self.tangent(i) * (1.0 - t) + self.tangent(i + 1) * t)
            .try_normalize(1e-12)
            .unwrap_or_else(|| self.direction(i));
        Some((c + rotation * offset, tangent))
    }
}

/// A tendon group's sheath path (only the part inside the hand).
#[derive(Clone, Debug, PartialEq)]
pub struct SheathPath {
    /// Rest points (hand frame), insertion first, and their bones.
    points: Vec<(Vector3<f64>, BoneId)>,
    joints: Vec<PathJoint>,
    /// Smallest fillet radius, m.
    min_radius: f64,
}

/// Where a joint's fillet goes at one pose (rest coordinates of the proximal bone).
struct Fillet {
    base: Vector3<f64>,
    direction: Vector3<f64>,
    /// Rest arc length limits: proximal points keep s <= s_p, distal s >= s_d.
    s_p: f64,
    s_d: f64,
    /// Fillet points from the distal to the proximal tangent point, and their rotations.
    arc: Vec<(Vector3<f64>, UnitQuaternion<f64>)>,
}

impl SheathPath {
    /// Resamples `centreline` (rest, insertion first) and finds the joints it
    /// crosses. Points past the wrist have no bone: their sheath is fixed to
    /// the carpals, the skeleton's root ([`WRIST_SHEATH`]). `min_radius` is
    /// the smallest fillet radius at a joint, m.
    pub fn new(
        skeleton: &HandSkeleton,
        rest: &[Isometry3<f64>],
        centreline: &[(Vector3<f64>, Option<BoneId>)],
        min_radius: f64,
    ) -> Self {
        let inside: Vec<(Vector3<f64>, BoneId)> = centreline
            .iter()
            .map(|(p, b)| (*p, b.unwrap_or(WRIST_SHEATH)))
            .collect();
        let mut points: Vec<(Vector3<f64>, BoneId)> = Vec::new();
        for w in inside.windows(2) {
            let ((a, ba), (b, bb)) = (w[0], w[1]);
            let n = ((b - a).norm() / PATH_SPACING).ceil().max(1.0) as usize;
            for k in 0..n {
                let t = k as f64 / n as f64;
                points.push((a + (b - a) * t, if t < 0.5 { ba } else { bb }));
            }
        }
        if let Some(&last) = inside.last() {
            points.push(last);
        }
        let mut joints = Vec::new();
        for i in 1..points.len() {
            let (d, p) = (points[i - 1].1, points[i].1);
            if d == p || skeleton.bones[d.0 as usize].parent != Some(p) {
                continue;
            }
            let centre = rest[d.0 as usize].translation.vector;
            let k = (0..points.len())
                .min_by(|&a, &b| {
                    let da = (points[a].0 - centre).norm();
                    let db = (points[b].0 - centre).norm();
                    da.total_cmp(&db)
                })
                .unwrap_or(i);
            let (lo, hi) = (k.saturating_sub(2), (k + 2).min(points.len() - 1));
            let direction = (points[lo].0 - points[hi].0)
                .try_normalize(1e-12)
                .unwrap_or(Vector3::y());
            joints.push(PathJoint {
                proximal: p,
                distal: d,
                centre,
                near: points[k].0,
                direction,
            });
        }
        Self {
            points,
            joints,
            min_radius,
        }
    }

    /// Number of rest path points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True for a path with no points.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The fillet of joint `j` when the distal bone is turned by `relative`
    /// (rest frame of the proximal bone), or `None` when the joint is straight.
    fn fillet(&self, j: &PathJoint, relative: &UnitQuaternion<f64>) -> Option<Fillet> {
        let (axis, theta) = relative.axis_angle()?;
        if theta < MIN_ANGLE {
            return None;
        }
        let e = axis.into_inner();
        let a = Unit::try_new(j.direction - e * e.dot(&j.direction), 1e-9)?.into_inner();
        let n = e.cross(&a);
        let d = j.near - j.centre;
        let r = d.dot(&n);
        let base = j.centre + e * e.dot(&d) + n * r;
        let rho = self.min_radius.max(-r);
        let tan = (0.5 * theta).tan();
        let x = base - a * (r * tan);
        let s_p = -(r + rho) * tan;
        let tp = base + a * s_p;
        let ra = relative * a;
        let b = Unit::try_new(ra - a, 1e-12)?.into_inner();
        let o = x + b * (rho / (0.5 * theta).cos());
        let steps = ((rho * theta / PATH_SPACING).ceil() as usize).max(2);
        let arc = (0..=steps)
            .rev()
            .map(|k| {
                let q = UnitQuaternion::from_axis_angle(&axis, theta * k as f64 / steps as f64);
                (o + q * (tp - o), q)
            })
            .collect();
        Some(Fillet {
            base,
            direction: a,
            s_p,
            s_d: -s_p,
            arc,
        })
    }

    /// How much shorter the path is with the bones at `transforms` than at
    /// `rest`, m: how far a tendon of fixed length held on it slides (its
    /// excursion; negative where the path lengthens).
    pub fn shortening(&self, rest: &[Isometry3<f64>], transforms: &[Isometry3<f64>]) -> f64 {
        self.posed(rest, rest).length() - self.posed(rest, transforms).length()
    }

    /// The path with the bones at `transforms`, given their `rest` transforms.
    pub fn posed(&self, rest: &[Isometry3<f64>], transforms: &[Isometry3<f64>]) -> PosedPath {
        let motion = |b: BoneId| transforms[b.0 as usize] * rest[b.0 as usize].inverse();
        let fillets: Vec<Option<Fillet>> = self
            .joints
            .iter()
            .map(|j| {
                let relative = (motion(j.proximal).inverse() * motion(j.distal)).rotation;
                self.fillet(j, &relative)
            })
            .collect();
        let mut out = PosedPath {
            points: Vec::with_capacity(self.points.len()),
            rotations: Vec::with_capacity(self.points.len()),
            arc: Vec::new(),
        };
        let mut prev: Option<BoneId> = None;
        for &(p, bone) in &self.points {
            if let Some(pb) = prev
                && pb != bone
                && let Some((j, Some(f))) = self
                    .joints
                    .iter()
                    .zip(&fillets)
                    .find(|(j, _)| j.distal == pb && j.proximal == bone)
            {
                let m = motion(j.proximal);
                for (q, rot) in &f.arc {
                    out.points.push((m * Point3::from(*q)).coords);
                    out.rotations.push(m.rotation * rot);
                }
            }
            prev = Some(bone);
            // points inside a fillet's span are replaced by the fillet
            let cut = self.joints.iter().zip(&fillets).any(|(j, f)| {
                f.as_ref().is_some_and(|f| {
                    let s = (p - f.base).dot(&f.direction);
                    (j.proximal == bone && s > f.s_p) || (j.distal == bone && s < f.s_d)
                })
            });
            if cut {
                continue;
            }
            let m = motion(bone);
            out.points.push((m * Point3::from(p)).coords);
            out.rotations.push(m.rotation);
        }
        out.arc = arc_lengths(&out.points);
        out
    }
}

/// Arc length from the first of `points` to each of them.
fn arc_lengths(points: &[Vector3<f64>]) -> Vec<f64> {
    std::iter::once(0.0)
        .chain(points.windows(2).scan(0.0, |l, w| {
            *l += (w[1] - w[0]).norm();
            Some(*l)
        }))
        .collect()
}

/// The point of segment [a, b] closest to `p`.
pub fn closest_on_segment(p: &Vector3<f64>, a: &Vector3<f64>, b: &Vector3<f64>) -> Vector3<f64> {
    let ab = b - a;
    let t = ((p - a).dot(&ab) / ab.norm_squared().max(f64::MIN_POSITIVE)).clamp(0.0, 1.0);
    a + ab * t
}

/// Distance from `p` to segment [a, b].
pub fn point_segment_distance(p: &Vector3<f64>, a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    (p - closest_on_segment(p, a, b)).norm()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A helix-like path with 1 mm steps that doubles back on itself, and
    /// points near and far: the pruned search gives what visiting every
    /// segment gives, to the bit.
    #[test]
    fn the_pruned_nearest_segment_is_the_exhaustive_one() {
        let points: Vec<Vector3<f64>> = (0..400)
            .map(|i| {
                let t = i as f64 * 0.02;
                Vector3::new(0.03 * t.cos(), 0.03 * (1.7 * t).sin(), 0.004 * t)
            })
            .collect();
        let n = points.len();
        let mut path = PosedPath {
            points,
            rotations: vec![UnitQuaternion::identity(); n],
            arc: Vec::new(),
        };
        path.arc = arc_lengths(&path.points);
        let mut seed = 12345u64;
        let mut rand = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for k in 0..2000 {
            let scale = if k % 2 == 0 { 0.01 } else { 0.1 };
            let base = path.points[k % n];
            let p = base + Vector3::new(rand(), rand(), rand()) * scale;
            assert_eq!(path.nearest(&p), path.nearest_by_all(&p), "point {p:?}");
        }
        // and a path with no arc lengths falls back to the exhaustive search
        path.arc.clear();
        let p = Vector3::new(0.01, 0.02, 0.0);
        assert_eq!(path.nearest(&p), path.nearest_by_all(&p));
    }
}
