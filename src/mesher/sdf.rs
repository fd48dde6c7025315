//! Signed distance functions (SDFs): the volumes the mesher fills, as a trait,
//! primitives for organ-like shapes and combinators (CSG, smooth blending,
//! offsets, rigid transforms).
//!
//! An SDF $f : \mathbb{R}^3 \to \mathbb{R}$ is negative inside the volume,
//! zero on its surface and positive outside; units are metres. An *exact* SDF
//! has $|f(p)| = \operatorname{dist}(p, \{f = 0\})$ and $|\nabla f| = 1$; the
//! mesher only needs the sign to be right and $f$ to be continuous (it finds
//! roots along lattice edges), but exact or 1-Lipschitz distances make the root
//! finding converge in a few steps.
//!
//! Primitives (exact unless stated): [`Sphere`], [`Cuboid`] (optionally with
//! rounded edges), [`Capsule`] (segment with radius), [`RoundCone`] (segment
//! with radius $r_0$ at $a$ and $r_1$ at $b$: a tapered capsule, the convex hull
//! of two spheres), [`Ellipsoid`] (approximate), and [`SdfFn`] (a user closure
//! with a bounding box).
//!
//! Combinators: [`Union`] $\min(a, b)$, [`Intersection`] $\max(a, b)$,
//! [`Difference`] $\max(a, -b)$ (these three are exact outside / bounds
//! inside, the usual CSG caveat), [`SmoothUnion`] (polynomial smooth minimum
//! $\min(a, b) - \tfrac{k}{4} \max(1 - |a - b| / k, 0)^2$ with blend radius
//! $k$), [`Offset`] $f - d$ (dilate for $d > 0$, erode for $d < 0$) and
//! [`Transformed`] (rigid motion: $f(R^T (p - t))$). [`SdfExt`] offers them as
//! methods: `a.union(b)`, `a.smooth_union(b, k)`, `a.offset(d)`, ...
//!
//! # References
//! - Hart, J. C. (1996). Sphere tracing: a geometric method for the antialiased
//!   ray tracing of implicit surfaces. *The Visual Computer* 12(10).
//! - Quílez, I. (2013–2024). *Distance functions* and *Smooth minimum*
//!   (iquilezles.org/articles/distfunctions, /articles/smin, /articles/ellipsoids).
//! - Labelle, F., Shewchuk, J. R. (2007). Isosurface stuffing: fast tetrahedral
//!   meshes with good dihedral angles. *ACM TOG* 26(3) (why continuity matters).

use std::fmt;
use std::sync::Arc;

use nalgebra::{Isometry3, Vector3};

pub use super::csg::{Difference, Intersection, Offset, SmoothUnion, Transformed, Union, smooth_min};

/// A volume given by a signed distance function: negative inside, metres.
///
/// `Sync` so that the mesher can evaluate it from several threads.
pub trait Sdf: Sync {
    /// Signed distance from `p` (metres) to the surface: negative inside, zero
    /// on the surface, positive outside.
    fn distance(&self, p: &Vector3<f64>) -> f64;

    /// An axis-aligned box `(min, max)` (metres) containing the surface and the
    /// interior: outside it the distance must be positive.
    fn bounds(&self) -> (Vector3<f64>, Vector3<f64>);
}

impl<T: Sdf + ?Sized> Sdf for &T {
    fn distance(&self, p: &Vector3<f64>) -> f64 {
        (**self).distance(p)
    }
    fn bounds(&self) -> (Vector3<f64>, Vector3<f64>) {
        (**self).bounds()
    }
}

impl<T: Sdf + ?Sized> Sdf for Box<T> {
    fn distance(&self, p: &Vector3<f64>) -> f64 {
        (**self).distance(p)
    }
    fn bounds(&self) -> (Vector3<f64>, Vector3<f64>) {
        (**self).bounds()
    }
}

impl<T: Sdf + Send + ?Sized> Sdf for Arc<T> {
    fn distance(&self, p: &Vector3<f64>) -> f64 {
        (**self).distance(p)
    }
    fn bounds(&self) -> (Vector3<f64>, Vector3<f64>) {
        (**self).bounds()
    }
}

/// Combinators as methods, for every [`Sdf`].
pub trait SdfExt: Sdf + Sized {
    /// `self ∪ other`: [`Union`].
    fn union<B: Sdf>(self, other: B) -> Union<Self, B> {
        Union::new(self, other)
    }
    /// `self ∩ other`: [`Intersection`].
    fn intersection<B: Sdf>(self, other: B) -> Intersection<Self, B> {
        Intersection::new(self, other)
    }
    /// `self \ other`: [`Difference`].
    fn difference<B: Sdf>(self, other: B) -> Difference<Self, B> {
        Difference::new(self, other)
    }
    /// Smooth union with blend radius `k` (metres): [`SmoothUnion`].
    fn smooth_union<B: Sdf>(self, other: B, k: f64) -> SmoothUnion<Self, B> {
        SmoothUnion::new(self, other, k)
    }
    /// Dilated by `amount` metres (eroded if negative): [`Offset`].
    fn offset(self, amount: f64) -> Offset<Self> {
        Offset::new(self, amount)
    }
    /// Moved rigidly by `motion` (body frame to world frame): [`Transformed`].
    fn transformed(self, motion: Isometry3<f64>) -> Transformed<Self> {
        Transformed::new(self, motion)
    }
    /// Boxed as a trait object (to mix shapes of different types).
    fn boxed(self) -> Box<dyn Sdf + Send>
    where
        Self: Send + 'static,
    {
        Box::new(self)
    }
}

impl<T: Sdf> SdfExt for T {}

/// A boxed SDF (shapes of different types in one list).
pub type BoxSdf = Box<dyn Sdf + Send>;

/// The union of `parts` (the first alone if it is the only one).
///
/// # Panics
/// If `parts` is empty.
pub fn union_all(mut parts: Vec<BoxSdf>) -> BoxSdf {
    let mut acc = parts.remove(0);
    for p in parts {
        acc = acc.union(p).boxed();
    }
    acc
}

/// Bounds grown by `r` metres on every side.
pub(super) fn grow(b: (Vector3<f64>, Vector3<f64>), r: f64) -> (Vector3<f64>, Vector3<f64>) {
    (b.0 - Vector3::repeat(r), b.1 + Vector3::repeat(r))
}

/// A sphere: $f(p) = |p - c| - r$ (exact).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sphere {
    /// Centre, metres.
    pub center: Vector3<f64>,
    /// Radius, metres.
    pub radius: f64,
}

impl Sphere {
    /// A sphere of `radius` metres around `center`.
    pub fn new(center: Vector3<f64>, radius: f64) -> Self {
        Self { center, radius }
    }
}

impl Sdf for Sphere {
    fn distance(&self, p: &Vector3<f64>) -> f64 {
        (p - self.center).norm() - self.radius
    }
    fn bounds(&self) -> (Vector3<f64>, Vector3<f64>) {
        grow((self.center, self.center), self.radius)
    }
}

/// An axis-aligned box, optionally with edges and corners rounded by
/// `rounding` (exact).
///
/// With $q = |p - c| - (e - \rho)$ componentwise ($e$ the half extents, $\rho$
/// the rounding radius): $f = |\max(q, 0)| + \min(\max_i q_i, 0) - \rho$.
/// Rotate it with [`Transformed`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cuboid {
    /// Centre, metres.
    pub center: Vector3<f64>,
    /// Half side lengths, metres.
    pub half_extents: Vector3<f64>,
    /// Rounding radius of edges and corners, metres (default 0: sharp); at most
    /// the smallest half extent.
    pub rounding: f64,
}

impl Cuboid {
    /// A sharp box with the given centre and half side lengths (metres).
    pub fn new(center: Vector3<f64>, half_extents: Vector3<f64>) -> Self {
        Self {
            center,
            half_extents,
            rounding: 0.0,
        }
    }

    /// The same box with edges and corners rounded by `radius` metres (clamped
    /// to `[0, min half extent]`); the outer dimensions are unchanged.
    pub fn rounded(mut self, radius: f64) -> Self {
        self.rounding = radius.clamp(0.0, self.half_extents.min());
        self
    }
}

impl Sdf for Cuboid {
    fn distance(&self, p: &Vector3<f64>) -> f64 {
        let r = self.rounding;
        let q = (p - self.center).abs() - (self.half_extents - Vector3::repeat(r));
        q.sup(&Vector3::zeros()).norm() + q.max().min(0.0) - r
    }
    fn bounds(&self) -> (Vector3<f64>, Vector3<f64>) {
        (self.center - self.half_extents, self.center + self.half_extents)
    }
}

/// A capsule: the points within `radius` of the segment `a`–`b` (exact).
///
/// $f(p) = |p - a - s\,(b - a)| - r$ with
/// $s = \operatorname{clamp}((p - a)\cdot(b - a) / |b - a|^2, 0, 1)$.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Capsule {
    /// First end of the axis, metres.
    pub a: Vector3<f64>,
    /// Second end of the axis, metres.
    pub b: Vector3<f64>,
    /// Radius, metres.
    pub radius: f64,
}

impl Capsule {
    /// A capsule of `radius` metres around the segment `a`–`b`.
    pub fn new(a: Vector3<f64>, b: Vector3<f64>, radius: f64) -> Self {
        Self { a, b, radius }
    }
}

impl Sdf for Capsule {
    fn distance(&self, p: &Vector3<f64>) -> f64 {
        let ba = self.b - self.a;
        let pa = p - self.a;
        let l2 = ba.norm_squared();
        let s = if l2 > 0.0 {
            (pa.dot(&ba) / l2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (pa - ba * s).norm() - self.radius
    }
    fn bounds(&self) -> (Vector3<f64>, Vector3<f64>) {
        grow((self.a.inf(&self.b), self.a.sup(&self.b)), self.radius)
    }
}

/// A round cone (tapered capsule): the convex hull of the sphere of radius
/// `r0` around `a` and the sphere of radius `r1` around `b` (exact).
///
/// In the plane through the axis, with $t$ the coordinate along the unit axis
/// $(b - a)/L$ from $a$ and $x$ the distance from the axis, the side line is
/// tangent to both circles and has unit outward normal
/// $n = (n_t, n_x) = ((r_0 - r_1)/L, \sqrt{1 - n_t^2})$. With
/// $u = n_x t - n_t x$ (the coordinate along the side line):
/// $f = |p - a| - r_0$ if $u < 0$, $f = |p - b| - r_1$ if $u > n_x L$, and
/// $f = n_t t + n_x x - r_0$ in between. If one sphere contains the other
/// ($|r_0 - r_1| \ge L$) this is the larger sphere. Fingers, tendons and
/// muscle bellies are chains of these.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoundCone {
    /// First end of the axis, metres.
    pub a: Vector3<f64>,
    /// Second end of the axis, metres.
    pub b: Vector3<f64>,
    /// Radius at `a`, metres.
    pub r0: f64,
    /// Radius at `b`, metres.
    pub r1: f64,
}

impl RoundCone {
    /// A tapered capsule from `a` (radius `r0`) to `b` (radius `r1`), metres.
    pub fn new(a: Vector3<f64>, b: Vector3<f64>, r0: f64, r1: f64) -> Self {
        Self { a, b, r0, r1 }
    }
}

impl Sdf for RoundCone {
    fn distance(&self, p: &Vector3<f64>) -> f64 {
        let ba = self.b - self.a;
        let l = ba.norm();
        let pa = p - self.a;
        let dr = self.r0 - self.r1;
        if l <= dr.abs() {
            // one sphere contains the other
            return if self.r0 >= self.r1 {
                pa.norm() - self.r0
            } else {
                (p - self.b).norm() - self.r1
            };
        }
        let axis = ba / l;
        let t = pa.dot(&axis);
        let x = (pa - axis * t).norm();
        let nt = dr / l;
        let nx = (1.0 - nt * nt).sqrt();
        let u = nx * t - nt * x;
        if u < 0.0 {
            pa.norm() - self.r0
        } else if u > nx * l {
            (p - self.b).norm() - self.r1
        } else {
            nt * t + nx * x - self.r0
        }
    }
    fn bounds(&self) -> (Vector3<f64>, Vector3<f64>) {
        let lo = (self.a - Vector3::repeat(self.r0)).inf(&(self.b - Vector3::repeat(self.r1)));
        let hi = (self.a + Vector3::repeat(self.r0)).sup(&(self.b + Vector3::repeat(self.r1)));
        (lo, hi)
    }
}

/// An axis-aligned ellipsoid with semi-axes `radii` (approximate SDF).
///
/// With $k_0 = |(p - c) / r|$ and $k_1 = |(p - c) / r^2|$ (componentwise
/// division), $f = k_0 (k_0 - 1) / k_1$. The zero set is exactly the ellipsoid
/// and the sign is exact; the magnitude is exact on the principal axes and
/// otherwise approximate (within the ratio of the largest to the smallest
/// semi-axis); it is not a distance far from the surface. Rotate it with
/// [`Transformed`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ellipsoid {
    /// Centre, metres.
    pub center: Vector3<f64>,
    /// Semi-axes along x, y, z, metres (positive).
    pub radii: Vector3<f64>,
}

impl Ellipsoid {
    /// An ellipsoid with the given centre and semi-axes (metres).
    pub fn new(center: Vector3<f64>, radii: Vector3<f64>) -> Self {
        Self { center, radii }
    }
}

impl Sdf for Ellipsoid {
    fn distance(&self, p: &Vector3<f64>) -> f64 {
        let d = p - self.center;
        let k0 = d.component_div(&self.radii).norm();
        let k1 = d.component_div(&self.radii.component_mul(&self.radii)).norm();
        if k1 > 0.0 {
            k0 * (k0 - 1.0) / k1
        } else {
            -self.radii.min()
        }
    }
    fn bounds(&self) -> (Vector3<f64>, Vector3<f64>) {
        (self.center - self.radii, self.center + self.radii)
    }
}

/// A user closure as an SDF, with the bounding box it cannot infer.
///
/// The closure must be negative inside, positive outside `bounds`, and
/// continuous; non-finite values make the mesher fail with the point.
pub struct SdfFn<F> {
    f: F,
    lo: Vector3<f64>,
    hi: Vector3<f64>,
}

impl<F: Fn(&Vector3<f64>) -> f64 + Sync> SdfFn<F> {
    /// Wraps `f` (metres to metres) with the box `lo`–`hi` (metres) that
    /// contains its zero set and interior.
    pub fn new(lo: Vector3<f64>, hi: Vector3<f64>, f: F) -> Self {
        Self { f, lo, hi }
    }
}

impl<F> fmt::Debug for SdfFn<F> {
    fn fmt(&self, fm: &mut fmt::Formatter<'_>) -> fmt::Result {
        fm.debug_struct("SdfFn")
            .field("lo", &self.lo)
            .field("hi", &self.hi)
            .finish_non_exhaustive()
    }
}

impl<F: Fn(&Vector3<f64>) -> f64 + Sync> Sdf for SdfFn<F> {
    fn distance(&self, p: &Vector3<f64>) -> f64 {
        (self.f)(p)
    }
    fn bounds(&self) -> (Vector3<f64>, Vector3<f64>) {
        (self.lo, self.hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    fn v(x: f64, y: f64, z: f64) -> Vector3<f64> {
        Vector3::new(x, y, z)
    }

    #[test]
    fn primitives_signs_and_distances() {
        let s = Sphere::new(v(1.0, 0.0, 0.0), 0.5);
        assert!((s.distance(&v(1.0, 0.0, 0.0)) + 0.5).abs() < 1e-15);
        assert!((s.distance(&v(2.0, 0.0, 0.0)) - 0.5).abs() < 1e-15);

        let b = Cuboid::new(v(0.0, 0.0, 0.0), v(1.0, 2.0, 3.0));
        assert!((b.distance(&v(0.0, 0.0, 0.0)) + 1.0).abs() < 1e-15);
        assert!((b.distance(&v(2.0, 3.0, 3.0)) - 2f64.sqrt()).abs() < 1e-15);
        let r = b.rounded(0.5);
        assert!((r.distance(&v(1.0, 0.0, 0.0))).abs() < 1e-15);
        // corner rounded: the sharp corner is now outside
        assert!(r.distance(&v(0.99, 1.99, 2.99)) > 0.0);

        let c = Capsule::new(v(0.0, 0.0, 0.0), v(0.0, 0.0, 1.0), 0.2);
        assert!((c.distance(&v(0.3, 0.0, 0.5)) - 0.1).abs() < 1e-15);
        assert!((c.distance(&v(0.0, 0.0, -0.5)) - 0.3).abs() < 1e-15);
    }

    #[test]
    fn round_cone_matches_capsule_and_spheres() {
        let (a, b) = (v(0.0, 0.0, 0.0), v(0.0, 0.0, 1.0));
        let cone = RoundCone::new(a, b, 0.2, 0.2);
        let cap = Capsule::new(a, b, 0.2);
        let tapered = RoundCone::new(a, b, 0.3, 0.1);
        for i in 0..200 {
            let t = i as f64 * 0.37;
            let p = v(t.sin() * 0.6, (1.3 * t).cos() * 0.5, (0.7 * t).sin() * 1.2 + 0.5);
            assert!((cone.distance(&p) - cap.distance(&p)).abs() < 1e-12);
            // the hull contains both spheres and is within the bigger capsule
            let d = tapered.distance(&p);
            assert!(d <= (p - a).norm() - 0.3 + 1e-12);
            assert!(d <= (p - b).norm() - 0.1 + 1e-12);
            assert!(d >= Capsule::new(a, b, 0.3).distance(&p) - 1e-12);
        }
        // the side line: from the tangent point on the sphere at a, along the line
        let nt: f64 = 0.2; // (r0 - r1) / L
        let nx = (1.0 - nt * nt).sqrt();
        let tangent = v(0.3 * nx, 0.0, 0.3 * nt);
        for i in 0..=10 {
            let s = i as f64 / 10.0 * nx; // the side has length nx * L
            let q = tangent + v(-nt, 0.0, nx) * s;
            assert!(tapered.distance(&q).abs() < 1e-12, "{s}: {}", tapered.distance(&q));
            assert!((tapered.distance(&(q + v(nx, 0.0, nt) * 0.05)) - 0.05).abs() < 1e-12);
        }
    }

    #[test]
    fn combinators() {
        let a = Sphere::new(v(0.0, 0.0, 0.0), 1.0);
        let b = Sphere::new(v(1.5, 0.0, 0.0), 1.0);
        let p = v(0.75, 0.0, 0.0);
        let u = a.union(b);
        let su = a.smooth_union(b, 0.4);
        assert!(su.distance(&p) < u.distance(&p));
        assert!((su.distance(&p) - (u.distance(&p) - 0.1)).abs() < 1e-12);
        let far = v(-0.5, 0.0, 0.0);
        assert_eq!(su.distance(&far), u.distance(&far));
        assert!(a.difference(b).distance(&v(1.0, 0.0, 0.0)) > 0.0);
        assert!(a.intersection(b).distance(&p) < 0.0);
        assert!((a.offset(0.5).distance(&v(2.0, 0.0, 0.0)) - 0.5).abs() < 1e-15);

        let m = Isometry3::from_parts(
            Translation3::new(1.0, 2.0, 3.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.5 * std::f64::consts::PI),
        );
        let cap = Capsule::new(v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), 0.1).transformed(m);
        assert!((cap.distance(&v(1.0, 3.0, 3.0)) + 0.1).abs() < 1e-12);
        let (lo, hi) = cap.bounds();
        assert!((lo - v(0.9, 1.9, 2.9)).norm() < 1e-12 && (hi - v(1.1, 3.1, 3.1)).norm() < 1e-12);
    }

    #[test]
    fn ellipsoid_sign_and_axes() {
        let e = Ellipsoid::new(v(0.0, 0.0, 0.0), v(1.0, 2.0, 3.0));
        assert!((e.distance(&v(2.0, 0.0, 0.0)) - 1.0).abs() < 1e-12);
        assert!((e.distance(&v(0.0, 0.0, 2.0)) + 1.0).abs() < 1e-12);
        assert!(e.distance(&v(0.0, 0.0, 0.0)) < 0.0);
        assert!(e.distance(&v(0.7, 1.4, 0.0)) < 0.0 && e.distance(&v(0.8, 1.6, 0.0)) > 0.0);
    }
}
