//! The settings of the hand body ([`super::HandBody`]): spring stiffnesses,
//! which vertices get which springs, and how the solve re-seats them.

/// Spring stiffnesses, as multiples of an organ's shear modulus times its
/// mean edge length ($k = c\,\mu\,\bar h$, N/m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodySettings {
    /// Tissue-to-bone ties. Default 50.
    pub bone_tie: f64,
    /// Tendon sheaths (across the tendon). Default 5.
    pub sheath: f64,
    /// A vertex is on a bone surface when its bone SDF is below this, m. Default 1e-4.
    pub on_bone: f64,
    /// Tendon vertices within this of the wrist end are its proximal end, m. Default 5e-3.
    pub tendon_end: f64,
    /// Envelope vertices closer to a joint centre than this many bone radii are
    /// not tied to the bones. Default 2.0.
    pub joint_free: f64,
    /// Envelope vertices inside a bone (the bones are embedded in the
    /// envelope) away from the joints move with it exactly, as Dirichlet
    /// conditions that leave the solve ([`crate::solver::frozen`]), instead
    /// of by a spring. Default true.
    pub prescribe_embedded: bool,
    /// Envelope vertices this far beyond a tendon's tube (m) follow its
    /// sheath too, so that the fat and the skin over a tendon move around a
    /// flexing joint with it. Default 6e-3: over the demo, the shipped
    /// hand's tendon vertices outside the drawn skin by more than 0.2 mm
    /// are at most 83 / 52 / 22 / 17 / 29 in a frame with 0 / 2 / 4 / 6 / 8 mm
    /// (`cargo run --release -p handsim-lab --example skin_cover --
    /// --sheath-fat MM`; 6 mm: at most 17, 0.97 mm deep).
    pub sheath_fat: f64,
    /// Muscle-to-envelope ties, as a multiple of the muscle's $\mu \bar h$. Default 5.
    pub coupling: f64,
    /// Ties of an organ's loose pieces (joined to the rest of it only at
    /// edges or vertices) to the rest, as a multiple of the organ's
    /// $\mu \bar h$ (0: none; see [`super::pieces`]). Default 5.
    pub pieces: f64,
    /// Tissue-on-bone contact springs, as a multiple of the organ's $\mu \bar h$
    /// (0: off). Default 50 (see [`super::contact`]).
    pub contact: f64,
    /// Vertices closer to a bone than this get a contact plane for the step, m. Default 1e-3.
    pub contact_margin: f64,
    /// The contact plane lies this far below the bone surface, m (the organ
    /// meshes and the bone capsules approximate the same surfaces differently,
    /// by up to about half a millimetre at rest; a vertex that lies deeper at
    /// rest gets its plane at its rest depth, see [`super::contact`]). Default
    /// 0.25e-3: the deepest
    /// skin vertex of the level-0 fist (30 frames, fat ν = 0.48) ends 1.48 mm
    /// inside a phalanx at 0.5e-3, 1.38 mm at 0 and 0.73 mm at 0.25e-3 (one
    /// vertex in the fold, so not monotonic; `HANDSIM_CONTACT_DEPTH` of
    /// `examples/pose_hand.rs`).
    pub contact_depth: f64,
    /// Skin self-contact springs, as a multiple of the envelope's $\mu \bar h$
    /// (0: off). Default 50, as the tissue-on-bone contact (see
    /// [`super::self_contact`]).
    pub self_contact: f64,
    /// Skin that faces a skin vertex nearer than this gets a contact plane
    /// for the step, m. Default 3e-3.
    pub self_contact_margin: f64,
    /// The self-contact plane lies this far in front of the other skin, m
    /// (the drawn skin is embedded in the simulated one and departs from it
    /// a little; a vertex whose facing skin is nearer at rest keeps its rest
    /// clearance). Default 1e-3.
    pub self_contact_gap: f64,
    /// Skin within this of a vertex along the skin at rest is its own
    /// neighbourhood, never in contact with it, m. Default 10e-3.
    pub self_contact_exclusion: f64,
    /// Contact between the skin and the tendons under it, as a multiple of
    /// the envelope's $\mu \bar h$ (0: off; see [`super::under_skin`]).
    /// Default 50. With it (and [`Self::under_skin_gap`] 2 mm) one vertex
    /// of the middle extensor ends outside the drawn skin in 10 of the 500
    /// frames of `skin_cover`, by at most 0.33 mm (without it, 74 frames and
    /// up to 2.44 mm, the extensors over flexed knuckles); the main job
    /// takes 453 Newton iterations instead of 386. At 100 only one frame
    /// shows a tendon (0.21 mm), but the 16-frame fist solved tightly
    /// (`tests/self_contact.rs`) ends with a tet inverted, and at 200 so
    /// does the 30-frame fist (`tests/hand_body.rs`). With a 0.5 mm gap
    /// the extensors still show in 28 of the 500 frames (up to 0.97 mm at
    /// 200), and a stiffer contact does not help (over the demo and
    /// acceptance poses 0.71 mm at 1000, 1.06 mm at 3000): the gap, not the
    /// stiffness, keeps them in. Its margin is
    /// [`Self::self_contact_margin`].
    pub under_skin: f64,
    /// A tendon stays at least this far under the skin, m (or a little less
    /// than its rest depth, where that is less; [`super::under_skin`]).
    /// Default 2e-3.
    pub under_skin_gap: f64,
    /// Skin-on-object contact springs, as a multiple of the envelope's
    /// $\mu \bar h$ (0: off; see [`super::object_contact`]). Default 2000:
    /// stiff enough that 1 N on the level-0 fingertip pad leaves the skin
    /// less than 0.1 mm inside the object.
    pub object_contact: f64,
    /// A skin point nearer to an object than this gets a contact plane, m.
    /// Default 3e-3.
    pub object_contact_margin: f64,
    /// The object contact plane lies this far in front of the object's
    /// surface, m. Default 0.05e-3.
    pub object_contact_gap: f64,
    /// [`super::HandBody::solve`] re-seats the sheaths and re-places the contact planes
    /// after each of the first this many Newton steps, then keeps them for the
    /// rest of the solve, so that the tail of the solve converges as fast as
    /// Newton on a fixed problem. Default 1. Re-seating after every step
    /// converges only linearly (the Newton Hessian does not see the seat move)
    /// and, on the level-0 fist, cycles between neighbouring seats.
    pub refresh_steps: usize,
    /// [`super::HandBody::move_bones`] carries the tissue with the bones
    /// ([`CarryWeights::carry`](crate::model::skinning::CarryWeights::carry)) before the solve, so that it starts near the new
    /// equilibrium. Default true.
    pub carry: bool,
    /// After [`super::HandBody::solve`] converges, the contact planes are re-placed
    /// where the tissue ended, and if that leaves the solve unconverged (tissue
    /// that came into a bone after the planes were placed) it continues, at
    /// most this many times. Default 2: without it, the equilibrium depends on
    /// where the tissue was after the first step (the level-0 pinch ends up
    /// to 1.6 mm from the equilibrium of its final contacts).
    pub contact_rounds: usize,
    /// A contact round continues the solve only if the re-placed planes
    /// raise the relative residual above this (new contacts deep enough to
    /// matter), else the solve ends there. Default 1e-2: continuing on every
    /// small change costs 1.6× the Newton iterations of the demo motion.
    pub contact_round_residual: f64,
}

impl Default for BodySettings {
    fn default() -> Self {
        Self {
            bone_tie: 50.0,
            sheath: 5.0,
            on_bone: 1e-4,
            tendon_end: 5e-3,
            joint_free: 2.0,
            prescribe_embedded: true,
            sheath_fat: 6e-3,
            coupling: 5.0,
            pieces: 5.0,
            contact: 50.0,
            contact_margin: 1e-3,
            contact_depth: 0.25e-3,
            self_contact: 50.0,
            self_contact_margin: 3e-3,
            self_contact_gap: 1e-3,
            self_contact_exclusion: 10e-3,
            under_skin: 50.0,
            under_skin_gap: 2e-3,
            object_contact: 2000.0,
            object_contact_margin: 3e-3,
            object_contact_gap: 0.05e-3,
            refresh_steps: 1,
            carry: true,
            contact_rounds: 2,
            contact_round_residual: 1e-2,
        }
    }
}
