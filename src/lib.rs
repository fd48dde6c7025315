//! # handsim
//!
//! Quasistatic simulation of the volumetric anatomy of the human hand, after
//! Zheng, Wang, Huang and Barbič, *Simulation of Hand Anatomy Using Medical
//! Imaging* (ACM TOG 41(6), 2022). Units are SI throughout (metres, kilograms,
//! seconds, pascals); scalars are `f64`.
//!
//! ## What is here (the foundation)
//! - [`fem`]: linear tet meshes ([`fem::Tet4Mesh`]) with validation, topology
//!   and TetGen/VTK files; stable neo-Hookean and St. Venant–Kirchhoff
//!   materials with PSD-projected stress derivatives; per-tet plastic strains
//!   $F_p$ (SPD) with the tet energy $V \det(F_p)\,\psi(F F_p^{-1})$ and its
//!   derivatives; attachments (zero-rest-length springs to moving targets).
//! - [`solver`]: the quasistatic problem $\min_x E(x)$ and its projected
//!   Newton solver: Hessian pattern built once, parallel assembly, faer sparse
//!   Cholesky with the symbolic analysis reused, backtracking line search, a
//!   [`solver::NewtonReport`] per solve.
//! - [`procedural`]: structured bars and spindles; [`scenes`]: the seed's
//!   straight-muscle experiment.
//!
//! - [`record`]: every frame to rerun (`.rrd`, live viewer) and MCAP with
//!   Foxglove schemas, on a writer thread (cargo features `rerun` and `mcap`,
//!   both on by default).
//!
//! - [`posespace`]: each organ's plastic strains at any pose from its example
//!   poses — the joints that affect the organ, Shepard-type weights with a
//!   Gaussian localization (a partition of unity, exact at the examples),
//!   log-Euclidean (or linear) blending, eigenvalues clamped to the examples'
//!   range with a counter.
//!
//! - [`runtime`]: the embeddable [`runtime::Runtime`]. Each step is one
//!   pipeline: pose at time $t$ (keyframes, a fixed pose or a closure) →
//!   skeleton (clamped to the joint limits; rapier bones) → plastic strains
//!   from a [`posespace::StrainSource`] → attachment targets follow the bones
//!   → projected Newton, warm started → frame (bone transforms, organ
//!   surfaces, tendon centrelines, [`runtime::StepStats`]) → recorder, if
//!   attached. [`runtime::Motion`] reads joint-angle keyframes from CSV or JSON.
//!
//! The hand model (rapier skeleton, organs, tendons) and offline fitting
//! ([`fit`]: the per-pose strains of every muscle fitted to scans, `handsim
//! fit`) build on this.
//!
//! ## Example: embedding the runtime
//! ```no_run
//! use handsim::model::HandModel;
//! use handsim::runtime::{Motion, Runtime, RuntimeSettings};
//! use handsim::skeleton::{Digit, Dof, Pose};
//!
//! // the shipped model (or `HandModel::load("assets/hand".as_ref())?`)
//! let mut runtime = Runtime::new(HandModel::generate(0)?, RuntimeSettings::default())?;
//! // a pose held, radians (the runtime clamps it to the joint limits) ...
//! let mut pose = Pose::default();
//! pose.set(Dof::McpFlexion(Digit::Index), 0.5);
//! runtime.set_pose(pose);
//! let frame = runtime.step()?;
//! println!("{} Newton iterations", frame.stats().newton_iterations);
//! // ... or keyframes with time, stepped at 30 fps
//! runtime.play(Motion::demo());
//! for _ in 0..10 {
//!     let frame = runtime.step()?;
//!     let skin = &frame.organs()[0].positions; // surface vertices, m (scene() names the organs)
//!     let bones = frame.bones(); // world-from-bone transforms
//!     println!("t = {:.2} s: {} skin vertices, {} bones", frame.time(), skin.len(), bones.len());
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! ## Example: a contracted muscle
//! ```
//! use handsim::fem::{Attachment, Material, PlasticStrain};
//! use handsim::procedural::spindle;
//! use handsim::solver::{NewtonSettings, NewtonSolver, QuasistaticProblem};
//! use nalgebra::Vector3;
//!
//! // a 6 cm spindle, both end caps held by springs
//! let grid = spindle(0.06, 0.008, 0.003, 3, 12)?;
//! let material = Material::stable_neo_hookean(5e4, 0.45)?; // Pa, Poisson ratio
//! let mut problem = QuasistaticProblem::new(grid.mesh.clone(), material);
//! for v in grid.layer(0).into_iter().chain(grid.layer(12)) {
//!     let rest = problem.mesh.vertices[v];
//!     problem.attachments.attachments.push(Attachment::vertex(&problem.mesh, v, 100.0, rest)?);
//! }
//! // contract every tet by 10 % along the fiber (the z axis)
//! let strain = PlasticStrain::contraction(&Vector3::z(), 0.9);
//! problem.set_strains(&vec![strain; problem.mesh.n_tets()])?;
//!
//! let mut solver = NewtonSolver::new(&problem, NewtonSettings::default())?;
//! let mut x = problem.mesh.vertices.clone(); // warm start: the previous solution
//! let report = solver.solve(&problem, &mut x)?;
//! assert!(report.converged && report.inverted_tets == 0);
//! println!("{report}");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # References
//! - Zheng, M., Wang, B., Huang, J., Barbič, J. (2022). Simulation of hand anatomy using medical imaging. ACM TOG 41(6).
//! - Smith, B., de Goes, F., Kim, T. (2018). Stable neo-Hookean flesh simulation. ACM TOG 37(2).
//! - Wang, B., Matcuk, G., Barbič, J. (2021). Modeling of personalized anatomy using plastic strains. ACM TOG 40(2).
#![warn(missing_docs)]

pub mod body;
pub mod fem;
pub mod fit;
pub mod groundtruth;
pub mod mesher;
pub mod model;
pub mod posespace;
pub mod procedural;
pub mod record;
pub mod runtime;
pub mod scenes;
pub mod skeleton;
pub mod solver;
