//! The `handsim` command-line tool.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod fit_command;
mod play_command;

use play_command::{FAILED_FRAMES, LiveArgs, Played, play, recover};

#[derive(Parser)]
#[command(name = "handsim", version, about = "Quasistatic simulation of hand anatomy")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Validate a hand asset folder (with manifest.json) or a TetGen mesh
    /// (`STEM.node` + `STEM.ele`) and print its statistics.
    Check {
        /// An asset folder, or the path stem of TetGen files (with or without the .node/.ele extension).
        path: PathBuf,
    },
    /// Generate the procedural hand (skeleton, organs, meshes, and the
    /// per-pose strain assets by ground-truth transfer) into an asset folder.
    Generate {
        /// Leave out the pose-space section (every strain identity).
        #[arg(long)]
        no_pose_space: bool,
        /// Level of detail, 0 (coarsest) to 3.
        #[arg(long, default_value_t = 0)]
        lod: u8,
        /// Grade the fat/skin envelope: refine its lattice at the skin around
        /// the digits' joints down to this edge length, mm (finer skin where
        /// it wraps a flexed joint, at a cost in frame time).
        #[arg(long, value_name = "MM")]
        graded_edge: Option<f64>,
        /// Output folder.
        #[arg(long, default_value = "assets/hand")]
        out: PathBuf,
    },
    /// Synthetic scans: simulate the ground-truth strains of the procedural
    /// hand at a level of detail in every example and validation pose and
    /// write each organ's posed surface: `OUT/topology/<organ>.obj` (rest
    /// surfaces) once and `OUT/<pose>.npy` ((n, 3) float32 posed surface
    /// vertices, organs concatenated), or `OUT/<pose>/<organ>.obj` with
    /// `--obj`; `OUT/scans.json` lists the poses, organ offsets and solver reports.
    Scans {
        /// Level of detail of the reference simulation (finer than the shipped 0).
        #[arg(long, default_value_t = 1)]
        lod: u8,
        /// Output folder.
        #[arg(long, default_value = "assets/hand/scans")]
        out: PathBuf,
        /// Frames from the neutral pose to each scanned pose.
        #[arg(long, default_value_t = 4)]
        frames: usize,
        /// Only these poses (comma-separated names); default every example and validation pose.
        #[arg(long)]
        only: Option<String>,
        /// Write OBJ surfaces per pose and organ instead of one npy per pose.
        #[arg(long)]
        obj: bool,
    },
    /// Fit the per-pose plastic strains of every muscle at every example pose
    /// of a hand asset folder to the (synthetic) scans and write them into the
    /// folder's pose space (`source = "fitted"`) with `fit_report.json`;
    /// `--shard i/n --partial-out DIR` runs one slice of the jobs, `--merge
    /// DIR...` merges the slices.
    Fit(fit_command::FitArgs),
    /// Play a motion file (CSV or JSON joint-angle keyframes, degrees; see
    /// the README or `handsim::runtime::motion`), or a scene file (TOML:
    /// motion, organs wanted, error budget; `handsim::runtime::scene`), on a
    /// hand model and record it to OUT/<file stem>.rrd and .mcap; with
    /// `--spawn` or `--connect` also stream it live to a rerun viewer.
    Play {
        /// The motion: `.csv` (header `time,<dof>,...`) or `.json` (`{"keyframes": [...]}`).
        #[arg(long, required_unless_present = "scene", conflicts_with = "scene")]
        motion: Option<PathBuf>,
        /// A scene (TOML): simulates only the tissue its motion moves, outputs only its organs.
        #[arg(long)]
        scene: Option<PathBuf>,
        /// Hand asset folder (without one, assets/hand, or the generated level-0 hand if that is missing).
        #[arg(long)]
        model: Option<PathBuf>,
        /// Folder for the recordings.
        #[arg(long, default_value = "recordings")]
        out: PathBuf,
        /// Solve without recording.
        #[arg(long)]
        no_record: bool,
        /// Frames per second.
        #[arg(long, default_value_t = 30.0)]
        fps: f64,
        /// Override the file's interpolation between keyframes.
        #[arg(long, value_parser = ["linear", "smoothstep"])]
        interpolation: Option<String>,
        /// Exit 0 even when frames failed (a solve that did not converge or
        /// left inverted tets); without it such a run exits 3.
        #[arg(long)]
        allow_failed_frames: bool,
        #[command(flatten)]
        live: LiveArgs,
    },
    /// Recover the frames of a recording whose run was killed (an `.rrd`
    /// without its footer, an MCAP file without its summary, such as the
    /// `NAME.EXT.<pid>.partial` files a killed `play` leaves): writes every
    /// complete record into a finished file that the ordinary readers open.
    Recover {
        /// The `.rrd` or `.mcap` file (the format is read from its first bytes).
        file: PathBuf,
        /// Where to write (must not exist). Default: NAME.recovered.EXT beside it.
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        // a folder is a hand model (its missing manifest is reported as such)
        Command::Check { path } if path.is_dir() => check_model(&path),
        Command::Check { path } => check(path),
        Command::Generate {
            lod,
            graded_edge,
            out,
            no_pose_space,
        } => generate(lod, graded_edge, &out, !no_pose_space),
        Command::Scans {
            lod,
            out,
            frames,
            only,
            obj,
        } => match scans(lod, &out, frames, only.as_deref(), obj) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::FAILURE
            }
        },
        Command::Fit(args) => match fit_command::fit(args) {
            Ok(true) => ExitCode::SUCCESS,
            Ok(false) => ExitCode::FAILURE,
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::FAILURE
            }
        },
        Command::Play {
            motion,
            scene,
            model,
            out,
            no_record,
            fps,
            interpolation,
            allow_failed_frames,
            live,
        } => match play(
            motion.as_deref(),
            scene.as_deref(),
            model.as_deref(),
            &out,
            no_record,
            fps,
            interpolation.as_deref(),
            &live,
        ) {
            Ok(Played::Stopped(signal)) => ExitCode::from(handsim::record::Interrupt::exit_code(signal)),
            Ok(Played::Done { failed }) if failed > 0 && !allow_failed_frames => {
                eprintln!(
                    "error: {failed} frames failed (not converged, or with inverted tets; see the summary): exit status {FAILED_FRAMES} (--allow-failed-frames: 0)"
                );
                ExitCode::from(FAILED_FRAMES)
            }
            Ok(Played::Done { .. }) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::FAILURE
            }
        },
        Command::Recover { file, out } => recover(&file, out.as_deref()),
    }
}

fn generate(level: u8, graded_edge: Option<f64>, out: &std::path::Path, pose_space: bool) -> ExitCode {
    let t = std::time::Instant::now();
    let Some(mut lod) = handsim::procedural::hand::LevelOfDetail::level(level) else {
        eprintln!(
            "error: --lod {level}: levels of detail are 0 to {}",
            handsim::procedural::hand::MAX_LEVEL
        );
        return ExitCode::FAILURE;
    };
    if let Some(mm) = graded_edge {
        let lattice = lod.envelope * 1e3;
        if !(mm.is_finite() && (0.5..lattice).contains(&mm)) {
            eprintln!("error: --graded-edge {mm}: must be at least 0.5 mm and below the lattice spacing, {lattice} mm");
            return ExitCode::FAILURE;
        }
        lod.envelope_min_edge = Some(mm * 1e-3);
    }
    eprintln!(
        "generating the procedural hand at level of detail {level}{} ...",
        graded_edge.map_or(String::new(), |mm| format!(
            ", envelope graded to {mm} mm at the joints"
        ))
    );
    let model: Result<_, Box<dyn std::error::Error>> = if pose_space {
        handsim::groundtruth::shipped_model_at(level, &lod).map_err(Into::into)
    } else {
        handsim::procedural::generate_hand_at(level, &lod).map_err(Into::into)
    };
    let model = match model {
        Ok(m) => m,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };
    eprintln!(
        "meshed {} organs, {} tets, in {:.2} s; writing {}",
        model.organs.len(),
        model.n_tets(),
        t.elapsed().as_secs_f64(),
        out.display()
    );
    match model.save(out) {
        Ok(()) => {
            print_model(&model);
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn scans(
    lod: u8,
    out: &std::path::Path,
    frames: usize,
    only: Option<&str>,
    obj: bool,
) -> Result<(), Box<dyn std::error::Error>> {
    use handsim::groundtruth::{
        GroundTruthField, GroundTruthSettings, ScanFolder, ScanSettings, example_poses, rest_surfaces, simulate_scan,
        validation_poses,
    };
    let t = std::time::Instant::now();
    let model = handsim::procedural::generate_hand(lod)?;
    let field = GroundTruthField::new(&model, &GroundTruthSettings::default())?;
    eprintln!(
        "level of detail {lod}: {} tets, ground truth ready in {:.2} s",
        model.n_tets(),
        t.elapsed().as_secs_f64()
    );
    let wanted: Option<Vec<&str>> = only.map(|s| s.split(',').map(str::trim).collect());
    let poses: Vec<(&str, handsim::skeleton::NamedPose)> = example_poses()
        .into_iter()
        .map(|p| ("example", p))
        .chain(validation_poses().into_iter().map(|p| ("validation", p)))
        .filter(|(_, p)| wanted.as_ref().is_none_or(|w| w.contains(&p.name.as_str())))
        .collect();
    if poses.is_empty() {
        return Err(format!("no pose matches --only {}", only.unwrap_or("")).into());
    }
    let settings = ScanSettings {
        frames,
        ..Default::default()
    };
    let folder = std::sync::Mutex::new(ScanFolder::create(out, lod, frames, &rest_surfaces(&model), obj)?);
    // the poses in parallel, each on one thread: the same scans as `handsim fit` simulates
    // (the solver's sums depend on the number of threads it runs on)
    let done = std::sync::atomic::AtomicUsize::new(0);
    handsim::fit::on_workers(
        &poses,
        |(set, pose)| -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
            let (organs, report) = simulate_scan(&model, &field, pose, &settings)?;
            folder
                .lock()
                .expect("scan folder lock")
                .add(set, pose, &organs, &report)?;
            eprintln!(
                "[{}/{}] {set} pose {}: {} Newton iterations, residual {:.1e} N{}, {} inverted tets, {:.1} s",
                done.fetch_add(1, std::sync::atomic::Ordering::SeqCst) + 1,
                poses.len(),
                pose.name,
                report.newton_iterations,
                report.residual_inf,
                if report.converged { "" } else { " (not converged)" },
                report.inverted_tets,
                report.seconds
            );
            Ok(())
        },
    )
    .into_iter()
    .collect::<Result<Vec<()>, _>>()
    .map_err(|e| e.to_string())?;
    eprintln!(
        "{} scans in {:.1} s, written to {}",
        poses.len(),
        t.elapsed().as_secs_f64(),
        out.display()
    );
    Ok(())
}

fn check_model(dir: &std::path::Path) -> ExitCode {
    match handsim::model::HandModel::load(dir) {
        Ok(model) => {
            println!(
                "{}: valid hand model (level of detail {})",
                dir.display(),
                model.level_of_detail
            );
            print_model(&model);
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn print_model(model: &handsim::model::HandModel) {
    println!("{} bones; organs:", model.skeleton.len());
    println!("| organ | kind | tets | vertices | E (Pa) | loose pieces (tied by the body) |");
    println!("|---|---|---|---|---|---|");
    for o in &model.organs {
        let report = o.mesh.report();
        println!(
            "| {} | {:?} | {} | {} | {:.3e} | {} |",
            o.name,
            o.kind,
            o.mesh.n_tets(),
            o.mesh.n_vertices(),
            o.material.lame.young(),
            report.face_components.saturating_sub(report.components)
        );
    }
    println!("total: {} tets", model.n_tets());
    if let Some(skin) = handsim::model::skin_check::SkinReport::of(model) {
        println!("{skin}");
        if !skin.is_whole() {
            println!(
                "  warning: the drawn skin is not whole (holes, non-manifold or misoriented edges, self-intersections, folds, or anatomy showing through)"
            );
        }
    }
    let fibers: Vec<String> = model
        .organs
        .iter()
        .filter_map(|o| {
            o.fibers
                .as_ref()
                .map(|f| format!("{} ({} handles)", o.name, f.handles.len()))
        })
        .collect();
    if fibers.is_empty() {
        println!("no stored fiber fields (handsim fit computes them)");
    } else {
        println!("fiber fields: {}", fibers.join(", "));
    }
    match &model.pose_space {
        None => println!("no pose space (every strain identity)"),
        Some(ps) => {
            let stored: Vec<&str> = model
                .organs
                .iter()
                .zip(&ps.strains)
                .filter(|(_, s)| s.is_some())
                .map(|(o, _)| o.name.as_str())
                .collect();
            println!(
                "pose space ({}, {}): {} example poses ({}); strains for {} organs, identity elsewhere",
                ps.origin.name(),
                ps.storage.name(),
                ps.examples.len(),
                ps.example_names().join(", "),
                stored.len()
            );
        }
    }
}

fn check(path: PathBuf) -> ExitCode {
    let stem = match path.extension().and_then(|e| e.to_str()) {
        Some("node" | "ele") => path.with_extension(""),
        _ => path,
    };
    match handsim::fem::mesh_io::read_tetgen_stem(&stem) {
        Ok(mesh) => {
            let report = mesh.report();
            let (lo, hi) = mesh.bounding_box();
            println!(
                "{}: {} vertices, {} tets",
                stem.display(),
                mesh.n_vertices(),
                mesh.n_tets()
            );
            println!(
                "  total volume {:.6e} m^3, tet volume {:.3e} .. {:.3e} m^3",
                mesh.total_volume(),
                report.min_volume,
                report.max_volume
            );
            println!("  bounding box {:?} .. {:?} m", lo.as_slice(), hi.as_slice());
            let faces = handsim::fem::topology::boundary_faces(&mesh.tets);
            println!(
                "  {} boundary triangles, {} connected pieces, {} face-connected",
                faces.len(),
                report.components,
                report.face_components
            );
            for w in report.warnings() {
                println!("  warning: {w}");
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
