//! Colours of a recording: one base colour per tissue, blended linearly toward
//! a highlight colour by the elastic strain,
//! $$c(\varepsilon) = (1 - t)\,c_{base} + t\,c_{high}, \qquad
//!   t = \mathrm{clamp}(\varepsilon / \varepsilon_{max}, 0, 1),$$
//! with $\varepsilon_{max}$ = [`super::SceneDescription::strain_range`]
//! (default 0.3, i.e. 30 % strain shows at full highlight).
//!
//! | tissue | unstrained | strained |
//! |---|---|---|
//! | skin (envelope) | skin tone (222, 178, 153) | red (217, 38, 26) |
//! | muscle | muscle red (184, 56, 51) | yellow (255, 217, 51) |
//! | tendon | ivory (237, 232, 209) | blue (38, 115, 242) |
//! | bone | bone (235, 224, 194), no strain | |

use super::OrganKind;

/// RGBA, 8 bits per channel.
pub type Rgba = [u8; 4];

/// Bone colour.
pub const BONE: Rgba = [235, 224, 194, 255];

/// Centreline colour of the tendon groups.
pub const CENTRELINE: Rgba = [20, 90, 220, 255];

/// Colour of the muscle fiber arrows (pale, to stand out on the muscle red).
pub const FIBER: Rgba = [245, 238, 220, 255];

/// A rigid object: a cool grey, apart from every tissue colour.
pub const OBJECT: Rgba = [150, 165, 185, 255];

/// The skin points pressed against an object and the force on it.
pub const CONTACT: Rgba = [230, 40, 160, 255];

/// `(unstrained, strained)` colours of a tissue.
pub fn tissue_colours(kind: OrganKind) -> (Rgba, Rgba) {
    match kind {
        OrganKind::Envelope => ([222, 178, 153, 255], [217, 38, 26, 255]),
        OrganKind::Muscle => ([184, 56, 51, 255], [255, 217, 51, 255]),
        OrganKind::Tendon => ([237, 232, 209, 255], [38, 115, 242, 255]),
    }
}

/// Colour of strain `strain` for `kind`, full highlight at `range` (non-finite: full highlight).
pub fn strain_colour(kind: OrganKind, strain: f32, range: f32) -> Rgba {
    let (lo, hi) = tissue_colours(kind);
    let t = if strain.is_finite() && range > 0.0 {
        (strain / range).clamp(0.0, 1.0)
    } else {
        1.0
    };
    std::array::from_fn(|i| (lo[i] as f32 + t * (hi[i] as f32 - lo[i] as f32)).round() as u8)
}

/// Colours of a whole surface.
pub fn strain_colours(kind: OrganKind, strain: &[f32], range: f32) -> Vec<Rgba> {
    strain.iter().map(|&s| strain_colour(kind, s, range)).collect()
}

/// The colour as floats in 0..=1 (Foxglove).
pub fn to_unit(c: Rgba) -> [f64; 4] {
    c.map(|v| v as f64 / 255.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ends_and_clamping() {
        for kind in [OrganKind::Envelope, OrganKind::Muscle, OrganKind::Tendon] {
            let (lo, hi) = tissue_colours(kind);
            assert_eq!(strain_colour(kind, 0.0, 0.3), lo);
            assert_eq!(strain_colour(kind, -1.0, 0.3), lo);
            assert_eq!(strain_colour(kind, 0.3, 0.3), hi);
            assert_eq!(strain_colour(kind, 7.0, 0.3), hi);
            assert_eq!(strain_colour(kind, f32::NAN, 0.3), hi);
            let mid = strain_colour(kind, 0.15, 0.3);
            for i in 0..3 {
                let (a, b) = (lo[i].min(hi[i]), lo[i].max(hi[i]));
                assert!(a <= mid[i] && mid[i] <= b);
            }
        }
    }
}
