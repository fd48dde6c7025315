//! Poses the neutral-strain hand (all plastic strains at identity) through a
//! sequence from the open hand to a fist and solves the equilibrium of all
//! organs together each frame, warm-started; prints the Newton report of every
//! frame and the tendon excursions.
//!
//! Run: `cargo run --release --example pose_hand [-- FRAMES [LOD [TARGET]]]`,
//! TARGET `fist` (default), `extension`, `index-mcp` (index MCP flexion
//! 0 -> 90°) or `opposition`. After the last frame it prints the checks of
//! [`handsim::body::checks`]: inverted tets, tissue inside bones, organs out of
//! the envelope, tendons out of their sheaths, and the tendon excursions.

use handsim::body::{BodySettings, HandBody};
use handsim::skeleton::{Pose, Skeleton};
use handsim::solver::{NewtonSettings, NewtonSolver};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let frames: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(10);
    let lod: u8 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(0);
    let model = handsim::procedural::generate_hand(lod)?;
    // HANDSIM_CONTACT=<factor> overrides the tissue-on-bone contact stiffness (0: off)
    let mut body_settings = BodySettings::default();
    if let Some(c) = std::env::var("HANDSIM_CONTACT").ok().and_then(|v| v.parse().ok()) {
        body_settings.contact = c;
    }
    // HANDSIM_UNDER_SKIN=<factor> overrides the skin–tendon contact stiffness (0: off)
    if let Some(c) = std::env::var("HANDSIM_UNDER_SKIN").ok().and_then(|v| v.parse().ok()) {
        body_settings.under_skin = c;
    }
    // HANDSIM_REFRESH=<steps> overrides BodySettings::refresh_steps
    if let Some(c) = std::env::var("HANDSIM_REFRESH").ok().and_then(|v| v.parse().ok()) {
        body_settings.refresh_steps = c;
    }
    // HANDSIM_CONTACT_DEPTH=<m> overrides BodySettings::contact_depth
    if let Some(c) = std::env::var("HANDSIM_CONTACT_DEPTH").ok().and_then(|v| v.parse().ok()) {
        body_settings.contact_depth = c;
    }
    // HANDSIM_HISTORY=1 prints every frame's residual history
    let history = std::env::var("HANDSIM_HISTORY").is_ok_and(|v| v == "1");
    let (body, mut state) = HandBody::new(&model, &body_settings)?;
    println!(
        "hand at level of detail {lod}: {} organs, {} tets, {} vertices, {} bone ties",
        body.organs.len(),
        state.problem.mesh.n_tets(),
        state.problem.mesh.n_vertices(),
        body.n_ties()
    );
    let mut skeleton = Skeleton::new(model.skeleton.clone());
    let settings = NewtonSettings {
        max_iterations: 100,
        ..Default::default()
    };
    let mut solver = NewtonSolver::new(&state.problem, settings)?;
    let mut x = state.problem.mesh.vertices.clone();
    let fist = match args.get(3).map(String::as_str) {
        None | Some("fist") => Pose::fist(),
        Some("index-mcp") => {
            let mut p = Pose::default();
            p.set(
                handsim::skeleton::Dof::McpFlexion(handsim::skeleton::Digit::Index),
                std::f64::consts::FRAC_PI_2,
            );
            p
        }
        Some("opposition") => Pose::thumb_opposition(),
        Some("extension") => Pose::extension(),
        Some(other) => {
            return Err(format!("unknown target pose '{other}' (fist, extension, index-mcp, opposition)").into());
        }
    };
    for f in 1..=frames {
        let pose = Pose::lerp(&Pose::default(), &fist, f as f64 / frames as f64);
        skeleton.set_pose(&pose);
        body.move_bones(&mut state, skeleton.transforms(), &mut x);
        let report = body.solve(&mut state, &mut solver, &mut x)?;
        println!("frame {f:2}: {report}");
        if history {
            let h: Vec<String> = report.residual_history.iter().map(|r| format!("{r:.1e}")).collect();
            println!(
                "          residuals {} (exact-Hessian steps {}, rejected {})",
                h.join(" "),
                report.exact_hessian_steps,
                report.exact_hessian_rejections
            );
            // where the residual is left: the vertices with the largest gradient
            let mut g = vec![nalgebra::Vector3::zeros(); x.len()];
            state.problem.energy_gradient(&x, &mut g);
            let mut order: Vec<usize> = (0..x.len()).collect();
            order.sort_by(|a, b| g[*b].norm().total_cmp(&g[*a].norm()));
            for &v in order.iter().take(4) {
                let organ = body
                    .organs
                    .iter()
                    .find(|o| o.vertices.contains(&v))
                    .map_or("?", |o| o.name.as_str());
                let atts: Vec<String> = state
                    .problem
                    .attachments
                    .attachments
                    .iter()
                    .filter(|a| a.vertices[..a.len as usize].contains(&(v as u32)) && a.stiffness > 0.0)
                    .map(|a| {
                        (if a.normal.is_some() {
                            "contact"
                        } else if a.slide.is_some() {
                            "sliding"
                        } else if a.len > 1 {
                            "tie"
                        } else {
                            "spring"
                        })
                        .to_string()
                    })
                    .collect();
                println!(
                    "          |g| {:.2e} N at vertex {v} ({organ}) {:?} attachments {}",
                    g[v].norm(),
                    x[v] * 1e3,
                    atts.join(",")
                );
            }
        }
    }
    println!(
        "coupling: {} muscle vertices tied to the envelope, {} outside it at rest",
        body.coupling.tied, body.coupling.outside
    );
    for (name, n) in body.inverted_per_organ(&state, &x) {
        if n > 0 {
            println!("  {name:24} {n} inverted tets");
        }
    }
    // where the inverted tets are: the nearest joint centre of each
    let transforms = skeleton.transforms();
    for (t, tet) in state.problem.mesh.tets.iter().enumerate() {
        if handsim::fem::mesh::signed_volume(&x, tet) <= 0.0 {
            let c = tet.iter().map(|&v| x[v as usize]).sum::<nalgebra::Vector3<f64>>() / 4.0;
            let (b, d) = model
                .skeleton
                .bones
                .iter()
                .filter(|b| b.flexion.is_some())
                .map(|b| (b, (transforms[b.id.0 as usize].translation.vector - c).norm()))
                .fold(
                    (None, f64::INFINITY),
                    |a, (b, d)| if d < a.1 { (Some(b), d) } else { a },
                );
            let organ = body
                .organs
                .iter()
                .find(|o| o.tets.contains(&t))
                .map_or("?", |o| o.name.as_str());
            let local = b.map(|b| transforms[b.id.0 as usize].inverse_transform_point(&nalgebra::Point3::from(c)));
            println!(
                "    inverted tet {t} of {organ}: {:.1} mm from the joint at the base of {} (bone frame {:.1?} mm)",
                d * 1e3,
                b.map_or("?", |b| b.name.as_str()),
                local.map(|p| p.coords * 1e3)
            );
        }
    }
    let pen = body.bone_penetration(&model.skeleton, skeleton.transforms(), &x, 0.5e-3);
    for p in pen.iter().filter(|p| p.max_depth > 0.0) {
        println!(
            "  {:24} deepest {:.2} mm inside a bone, {} vertices deeper than 0.5 mm {:?}",
            p.organ,
            p.max_depth * 1e3,
            p.beyond,
            p.bones
        );
    }
    for (name, n) in body.outside_envelope(&state, &x) {
        if n > 0 {
            println!("  {name:24} {n} vertices out of the envelope");
        }
    }
    for (name, d) in body.sheath_deviation(&state, &x) {
        println!("  {name:24} {:.2} mm off its sheath at most", d * 1e3);
    }
    for (name, e) in body.tendon_excursions(&state, &x) {
        println!("  {name:24} excursion {:+.1} mm", e * 1e3);
    }
    Ok(())
}
