//! The skin's three sets of contact springs, built from one lookup of the
//! envelope: its self-contact ([`super::self_contact`]), its contact with the
//! tendons under it ([`super::under_skin`]) and with rigid objects
//! ([`super::object_contact`]). Each set's stiffness is its
//! [`BodySettings`] factor times the envelope's $\mu \bar h$; a factor of 0
//! leaves the set out.

use nalgebra::Vector3;

use super::object_contact::ObjectContact;
use super::self_contact::SelfContact;
use super::under_skin::UnderSkin;
use super::{BodySettings, OrganSlice, mean_edge};
use crate::fem::Attachment;
use crate::model::HandModel;
use crate::model::anatomy::OrganKind;

/// The surface triangles of every organ of `kind`, in combined-mesh ids.
fn surfaces(model: &HandModel, organs: &[OrganSlice], kind: OrganKind) -> Vec<[u32; 3]> {
    model
        .organs
        .iter()
        .zip(organs)
        .filter(|(o, _)| o.kind == kind)
        .flat_map(|(o, s)| {
            let v0 = s.vertices.start as u32;
            o.surface.iter().map(move |t| t.map(|v| v + v0))
        })
        .collect()
}

/// The three sets, pushed onto `atts` (module docs); `free` admits the
/// vertices that are neither tied nor prescribed, `rest` is the body at rest.
pub(super) fn skin_springs(
    model: &HandModel,
    organs: &[OrganSlice],
    settings: &BodySettings,
    rest: &[Vector3<f64>],
    free: impl Fn(usize) -> bool + Copy,
    atts: &mut Vec<Attachment>,
) -> (Option<SelfContact>, Option<UnderSkin>, Option<ObjectContact>) {
    let Some(envelope) = model.organs.iter().find(|o| o.kind == OrganKind::Envelope) else {
        return (None, None, None);
    };
    let unit = envelope.material.lame.mu * mean_edge(&envelope.mesh);
    let skin = surfaces(model, organs, OrganKind::Envelope);
    let self_contact = (settings.self_contact > 0.0)
        .then(|| SelfContact::new(skin.clone(), rest, free, settings.self_contact * unit, settings, atts));
    let under_skin = (settings.under_skin > 0.0).then(|| {
        let tendons = surfaces(model, organs, OrganKind::Tendon);
        UnderSkin::new(skin.clone(), tendons, rest, free, settings.under_skin * unit, atts)
    });
    let objects = (settings.object_contact > 0.0)
        .then(|| ObjectContact::new(&skin, rest, free, settings.object_contact * unit, atts));
    (self_contact, under_skin, objects)
}
