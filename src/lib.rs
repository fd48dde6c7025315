//! # handsim
//!
//! Quasistatic simulation of the volumetric anatomy of the human hand — rigid
//! bones, muscles, ten tendon groups, fat and skin — after Zheng, Wang, Huang
//! and Barbič, *Simulation of Hand Anatomy Using Medical Imaging* (ACM TOG
//! 41(6), 2022). Units are SI throughout (metres, kilograms, seconds,
//! pascals); the numerics are `f64`.
//!
//! ## The layers
//! Each module uses only the modules of the layers below it (the test
//! `tests/layers.rs` checks every `crate::` path against this list):
//!
//! ```text
//!  offline tools   fit            per-pose strains fitted to scans (`handsim fit`)
//!                  groundtruth    synthetic ground truth, scans, accuracy
//!                  procedural     the generated hand (meshes, organs, a model)
//!  output          record         rerun and MCAP sinks, the writer thread
//!  runtime         runtime        pose -> strains -> bones -> solve -> frame
//!  simulation      body           the organs combined and tied to the bones
//!                  posespace      strains interpolated across pose space
//!                  fibers         muscle fiber fields and handle tets
//!  data            model          the hand model, its asset folder and loader
//!  core            geometry       triangle surfaces, closest points, distances
//!                  mesher         SDFs and isosurface stuffing
//!                  skeleton       bones, joints, rapier multibody, fingertip IK
//!                  solver         projected Newton, sparse Cholesky
//!                  fem            tet meshes, materials, plastic strains
//!                  math           nalgebra <-> glam (the app boundary)
//! ```
//!
//! - [`fem`]: linear tet meshes ([`fem::Tet4Mesh`]) with validation, topology
//!   and TetGen/VTK files; stable neo-Hookean and St. Venant–Kirchhoff
//!   materials with PSD-projected stress derivatives; per-tet plastic strains
//!   $F_p$ (SPD) with the tet energy $V \det(F_p)\,\psi(F F_p^{-1})$ and its
//!   derivatives; attachments (zero-rest-length springs to moving targets);
//!   discrete operators (Laplacian, biharmonic).
//! - [`solver`]: the quasistatic problem $\min_x E(x)$ and its projected
//!   Newton solver: Hessian pattern built once, parallel assembly, sparse
//!   Cholesky (faer, and a tree-parallel factorization) with the symbolic
//!   analysis reused, backtracking line search, a [`solver::NewtonReport`] per
//!   solve; Dirichlet-constrained solves.
//! - [`skeleton`]: the 20 bones with measured proportions and joint limits,
//!   a rapier multibody in reduced coordinates whose forward kinematics
//!   places them, and fingertip inverse kinematics.
//! - [`model`]: the static hand model ([`model::HandModel`]: skeleton,
//!   organs, materials, regions, tendon paths, fibers, render surface,
//!   per-pose strain assets), saved to and loaded from a validated folder.
//! - [`body`]: all organs as one quasistatic problem, tied to the bones,
//!   coupled to each other, tendons in sliding sheaths, tissue-on-bone contact.
//! - [`posespace`]: each organ's plastic strains at any pose from its example
//!   poses (Shepard-type weights with a Gaussian localization, log-Euclidean
//!   blending, eigenvalues clamped to the examples' range with a counter).
//! - [`runtime`]: the embeddable [`runtime::Runtime`]: each step is one
//!   pipeline (pose at time $t$ → skeleton → plastic strains → attachment
//!   targets → projected Newton, warm started → [`runtime::Frame`]).
//! - [`record`]: every frame to rerun (`.rrd`, live viewer) and MCAP with
//!   Foxglove schemas, on a writer thread (cargo features `rerun` and `mcap`,
//!   both on by default).
//! - [`procedural`], [`groundtruth`], [`fit`]: the offline tools that make,
//!   measure and fit a model.
//!
//! ## Example: embedding the runtime
//! ```no_run
//! use handsim::model::HandModel;
//! use handsim::runtime::{Motion, Runtime, RuntimeSettings};
//! use handsim::skeleton::{Digit, Dof, Pose};
//!
//! let model = HandModel::load("assets/hand".as_ref())?; // the shipped model
//! let mut runtime = Runtime::new(model, RuntimeSettings::default())?;
//! // a pose held, radians (the runtime clamps it to the joint limits) ...
//! let mut pose = Pose::default();
//! pose.set(Dof::McpFlexion(Digit::Index), 0.5);
//! runtime.set_pose(pose);
//! let frame = runtime.step()?;
//! println!("{} Newton iterations", frame.stats.newton_iterations);
//! // ... or keyframes with time, stepped at 30 fps
//! runtime.play(Motion::demo());
//! for _ in 0..10 {
//!     let frame = runtime.step()?;
//!     let skin = &frame.organs[0].positions; // glam::Vec3, m (scene() names the organs)
//!     let tip = frame.bones[15].translation; // glam::DAffine3, world from bone
//!     println!("t = {:.2} s: {} skin vertices, bone 15 at {tip}", frame.time, skin.len());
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
pub mod fibers;
pub mod fit;
pub mod geometry;
pub mod groundtruth;
pub mod math;
pub mod mesher;
pub mod model;
pub mod posespace;
pub mod procedural;
pub mod record;
pub mod runtime;
pub mod skeleton;
pub mod solver;
