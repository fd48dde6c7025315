//! Speed against accuracy: sweep the knobs that trade time for
//! error, and measure each setting's median step time and its surface error
//! against the ground-truth scans at the held-out validation poses.
//!
//! For every setting and validation pose, the runtime drives the hand from
//! the neutral pose to the pose in `--frames` frames (the motion the scans
//! were made with) and the skin, muscle and tendon surfaces at the end are
//! compared with the level-1 scan ([`handsim::groundtruth::organ_errors`],
//! the symmetric surface error; the skin is the envelope's surface more than
//! 1 mm from the bones, as in `pose_space_accuracy`). A setting's time is
//! the median over all its frames of the runtime step (strains, bones,
//! solve); its error the mean over the poses of the skin (and muscle) mean
//! errors, and the max of the maxima.
//!
//! Knobs: Newton tolerance and iteration cap, the warm start (carrying the
//! tissue with the bones) and its extrapolation, the contact rounds, the interpolation (log-Euclidean
//! or linear), the number of example poses the pose space uses, and the level
//! of detail (level 1 with ground-truth-transfer strains: the same mesh as
//! the scans, so its error is only the pose space's — an optimistic figure).
//!
//! Output: a table on stdout, `OUT.csv`, and a chart `OUT.svg` / `OUT.png`
//! (skin mean error against median time per frame, both logarithmic, one
//! marker per setting, the Pareto front drawn; plotters). The chart needs a
//! TrueType font to measure and draw its text (DejaVu Sans; `--font FILE`
//! for another); without one, only the CSV is written.
//!
//! Run: `cargo run --release -p handsim-lab --example speed_vs_accuracy -- --scans DIR`
//! with DIR from `handsim scans --lod 1 --frames 4 --out DIR --only
//! relaxed,half_fist,...` (the 9 validation poses; without `--scans` they
//! are simulated first, about 2.5 minutes). `--only a,b` runs only the
//! named settings, `--poses` only some poses, `--out STEM` (default
//! `docs/speed_vs_accuracy`); `--chart-from STEM.csv` only redraws the
//! chart of an earlier run. The CSV quotes the setting names.

use std::error::Error;
use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

use clap::Parser;
use handsim::groundtruth::{
    GroundTruthField, GroundTruthSettings, OrganError, ScanFolder, ScanSettings, ScannedOrgan, organ_errors,
    runtime_surfaces, simulate_scan, skin_only, validation_poses,
};
use handsim::model::HandModel;
use handsim::model::anatomy::OrganKind;
use handsim::posespace::{Blend, HandPoseSpace, HandPoseSpaceSettings, InterpolationSettings};
use handsim::runtime::RuntimeSettings;
use handsim::skeleton::NamedPose;
use handsim::solver::{FactorPrecision, FactorReuse};
use plotters::coord::combinators::BindKeyPoints;
use plotters::prelude::*;

#[derive(Parser)]
#[command(about = "Median step time against surface error at the held-out poses, per runtime setting")]
struct Args {
    /// Shipped hand asset folder (level 0).
    #[arg(long, default_value = "assets/hand")]
    model: PathBuf,
    /// Validation scans (`handsim scans`); default: simulate them.
    #[arg(long)]
    scans: Option<PathBuf>,
    /// Frames from neutral to each pose (must match the scans).
    #[arg(long, default_value_t = 4)]
    frames: usize,
    /// Only these settings (comma-separated names; default all).
    #[arg(long, value_delimiter = ',')]
    only: Vec<String>,
    /// Only these validation poses (default all).
    #[arg(long, value_delimiter = ',')]
    poses: Vec<String>,
    /// Output stem: STEM.csv, STEM.svg, STEM.png.
    #[arg(long, default_value = "docs/speed_vs_accuracy")]
    out: PathBuf,
    /// Only redraw the chart from this CSV (one this example wrote); measures nothing.
    #[arg(long)]
    chart_from: Option<PathBuf>,
    /// A further model folder as a chart point at the default settings,
    /// `NAME=DIR` (repeatable; e.g. a graded envelope from `handsim generate
    /// --graded-edge MM`).
    #[arg(long, value_name = "NAME=DIR")]
    model_point: Vec<String>,
    /// TrueType font for the PNG's text.
    #[arg(long, default_value = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf")]
    font: PathBuf,
}

/// Which model a setting runs.
#[derive(Clone, Copy, PartialEq)]
enum Which {
    /// The shipped level-0 hand with its fitted strains.
    Shipped,
    /// The shipped hand with only the first `n` example poses (neutral first).
    Examples(usize),
    /// Level 1 generated, ground-truth-transfer strains.
    Level1,
    /// A model folder given with `--model-point` (index into them).
    Folder(usize),
}

struct Setting {
    name: String,
    which: Which,
    blend: Blend,
    runtime: RuntimeSettings,
}

fn settings() -> Vec<Setting> {
    let base = RuntimeSettings::default();
    // the solver's own rule for the exact Hessian (below a residual of 1e-2)
    let solver = handsim::solver::NewtonSettings::default();
    let with = |f: &dyn Fn(&mut RuntimeSettings)| {
        let mut s = base.clone();
        f(&mut s);
        s
    };
    let s = |name: &str, which, blend, runtime| Setting {
        name: name.to_string(),
        which,
        blend,
        runtime,
    };
    use Blend::{Linear, LogEuclidean as Log};
    use Which::*;
    vec![
        s("default", Shipped, Log, base.clone()),
        s(
            "previous default: tol 1e-4, 2 rounds, exact below 1e-2",
            Shipped,
            Log,
            with(&|r| {
                r.newton.tolerance = 1e-4;
                r.body.contact_rounds = 2;
                r.newton.exact_hessian_below = solver.exact_hessian_below;
                r.newton.exact_hessian_retry = solver.exact_hessian_retry;
            }),
        ),
        s(
            "exact below 1e-2",
            Shipped,
            Log,
            with(&|r| {
                r.newton.exact_hessian_below = solver.exact_hessian_below;
                r.newton.exact_hessian_retry = solver.exact_hessian_retry;
            }),
        ),
        s("2 contact rounds", Shipped, Log, with(&|r| r.body.contact_rounds = 2)),
        s("tol 1e-6", Shipped, Log, with(&|r| r.newton.tolerance = 1e-6)),
        s("tol 1e-4", Shipped, Log, with(&|r| r.newton.tolerance = 1e-4)),
        s("tol 1e-3", Shipped, Log, with(&|r| r.newton.tolerance = 1e-3)),
        s("tol 1e-1", Shipped, Log, with(&|r| r.newton.tolerance = 1e-1)),
        s(
            "f64 factor",
            Shipped,
            Log,
            with(&|r| r.newton.factor_precision = FactorPrecision::Double),
        ),
        s("cap 3 its", Shipped, Log, with(&|r| r.newton.max_iterations = 3)),
        s(
            "factor reuse",
            Shipped,
            Log,
            with(&|r| r.newton.reuse = FactorReuse::ON),
        ),
        s("no extrapolation", Shipped, Log, with(&|r| r.extrapolate = false)),
        s(
            "no warm start",
            Shipped,
            Log,
            with(&|r| {
                r.body.carry = false;
                r.extrapolate = false;
            }),
        ),
        s("linear blend", Shipped, Linear, base.clone()),
        s("5 example poses", Examples(5), Log, base.clone()),
        s("2 example poses", Examples(2), Log, base.clone()),
        s("level 1", Level1, Log, base.clone()),
    ]
}

/// One setting's figures.
struct Measured {
    name: String,
    median_ms: f64,
    skin_mean: f64,
    skin_max: f64,
    muscle_mean: f64,
    iterations: usize,
    not_converged: usize,
    inverted: usize,
    /// The drawn skin at the poses' ends: holes (at rest, the same at every
    /// pose), the most vertices of bones, muscles and tendons more than
    /// 0.2 mm outside it and the deepest (mm), the most self-intersecting
    /// triangle pairs, and whether it was whole at every pose.
    skin_holes: usize,
    outside: usize,
    outside_mm: f64,
    intersecting: usize,
    whole: bool,
}

/// Mean of the means and max of the maxima over the organs of `kind`, mm.
fn summarize(errors: &[OrganError], model: &HandModel, kind: OrganKind) -> (f64, f64) {
    let of: Vec<&OrganError> = errors
        .iter()
        .filter(|e| model.organ(&e.name).is_some_and(|o| o.kind == kind))
        .collect();
    let n = of.len().max(1) as f64;
    (
        1e3 * of.iter().map(|e| e.error.mean).sum::<f64>() / n,
        1e3 * of.iter().map(|e| e.error.max).fold(0.0, f64::max),
    )
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s.get(s.len() / 2).copied().unwrap_or(0.0)
}

/// The shipped model with only its first `n` example poses.
fn with_examples(model: &HandModel, n: usize) -> HandModel {
    let mut m = model.clone();
    if let Some(ps) = m.pose_space.as_mut() {
        ps.examples.truncate(n);
        for fields in ps.strains.iter_mut().flatten() {
            fields.truncate(n);
        }
        for origins in ps.field_origins.iter_mut().flatten() {
            origins.truncate(n);
        }
    }
    m
}

/// Indices of the settings on the Pareto front (no other is both faster
/// and more accurate), by increasing time.
fn pareto(points: &[Measured]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..points.len()).collect();
    order.sort_by(|&a, &b| points[a].median_ms.total_cmp(&points[b].median_ms));
    let mut front = Vec::new();
    let mut best = f64::INFINITY;
    for i in order {
        if points[i].skin_mean < best {
            best = points[i].skin_mean;
            front.push(i);
        }
    }
    front
}

/// The range of whole decades around `[lo, hi]` (logarithmic axes label decades).
fn decades(lo: f64, hi: f64) -> std::ops::Range<f64> {
    let lo = 10f64.powf(lo.max(1e-9).log10().floor());
    let hi = 10f64.powf(hi.max(lo * 1.01).log10().ceil());
    lo..hi
}

fn chart<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    points: &[Measured],
) -> Result<(), Box<dyn Error>>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (t0, t1) = points.iter().fold((f64::INFINITY, 0f64), |(a, b), p| {
        (a.min(p.median_ms), b.max(p.median_ms))
    });
    let (e0, e1) = points.iter().fold((f64::INFINITY, 0f64), |(a, b), p| {
        (a.min(p.skin_mean), b.max(p.skin_mean))
    });
    let (y_lo, y_hi) = (e0.min(0.5) * 0.8, e1.max(0.5) * 1.25);
    let mut c = ChartBuilder::on(&root)
        .caption(
            "level-0 hand at the 9 held-out poses: skin error against time per frame",
            ("sans-serif", 20),
        )
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d(decades(t0, t1).log_scale(), {
            // a log axis within one decade: label these errors, mm
            let (lo, hi) = (y_lo, y_hi);
            let keys = [
                0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.5, 0.6, 0.8, 1.0, 1.5, 2.0, 3.0, 5.0,
            ];
            (lo..hi)
                .log_scale()
                .with_key_points(keys.into_iter().filter(|k| (lo..hi).contains(k)).collect())
        })?;
    c.configure_mesh()
        .x_labels(12)
        .y_labels(12)
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| format!("{v:.2}"))
        .x_desc("median time per frame (ms, log)")
        .y_desc("skin mean error against the scans (mm, log)")
        .label_style(("sans-serif", 14))
        .draw()?;
    let front = pareto(points);
    c.draw_series(LineSeries::new(
        front.iter().map(|&i| (points[i].median_ms, points[i].skin_mean)),
        RED.stroke_width(2),
    ))?
    .label("Pareto front")
    .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], RED.stroke_width(2)));
    // the accuracy target: skin mean error 0.5 mm
    let (x0, x1) = (decades(t0, t1).start, decades(t0, t1).end);
    c.draw_series(LineSeries::new([(x0, 0.5), (x1, 0.5)], BLACK.mix(0.5)))?
        .label("0.5 mm skin budget")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.mix(0.5)));
    c.draw_series([Text::new("0.5 mm", (x0 * 1.03, 0.5 * 1.03), ("sans-serif", 13))])?;
    c.draw_series(
        points
            .iter()
            .filter(|p| p.whole)
            .map(|p| Circle::new((p.median_ms, p.skin_mean), 5, BLUE.filled())),
    )?
    .label("setting: skin whole at every held-out pose")
    .legend(|(x, y)| Circle::new((x + 10, y), 5, BLUE.filled()));
    c.draw_series(
        points
            .iter()
            .filter(|p| !p.whole)
            .map(|p| Cross::new((p.median_ms, p.skin_mean), 6, RED.stroke_width(2))),
    )?
    .label("setting: skin not whole (a hole, anatomy > 0.2 mm outside, or self-intersection)")
    .legend(|(x, y)| Cross::new((x + 10, y), 6, RED.stroke_width(2)));
    // names where they do not overprint (the table in docs/performance.md lists every
    // setting): the default first (always), then the front, then the rest, each only
    // if its label's box (about 8 px per character of the 13 px font on a
    // 1000 × 700 chart, from where the text starts, in decades of each log
    // axis) misses the boxes of those already named and every other marker
    let (x_decades, y_decades) = ((t1 / t0).log10().ceil().max(1.0), (y_hi / y_lo).log10());
    let (px_x, px_y) = (x_decades / 900.0, y_decades / 580.0);
    let boxed = |i: usize| {
        let (x, y) = (
            (points[i].median_ms * 1.04).log10(),
            (points[i].skin_mean * 1.015).log10(),
        );
        let w = points[i].name.chars().count() as f64 * 8.0 * px_x;
        (x, x + w, y - 4.0 * px_y, y + 16.0 * px_y)
    };
    let marker = |j: usize| {
        let (x, y) = (points[j].median_ms.log10(), points[j].skin_mean.log10());
        (x - 6.0 * px_x, x + 6.0 * px_x, y - 6.0 * px_y, y + 6.0 * px_y)
    };
    let apart = |b: (f64, f64, f64, f64), o: (f64, f64, f64, f64)| b.1 < o.0 || o.1 < b.0 || b.3 < o.2 || o.3 < b.2;
    let mut priority: Vec<usize> = vec![0];
    priority.extend(front.iter().copied());
    let mut order: Vec<usize> = (0..points.len()).collect();
    order.sort_by(|&a, &b| points[a].median_ms.total_cmp(&points[b].median_ms));
    priority.extend(order);
    let mut named: Vec<usize> = Vec::new();
    for i in priority {
        let b = boxed(i);
        if named.contains(&i) {
            continue;
        }
        // the default is always named
        let clear = named.is_empty()
            || named.iter().all(|&j| apart(b, boxed(j)))
                && (0..points.len()).filter(|&j| j != i).all(|j| apart(b, marker(j)));
        if clear {
            named.push(i);
        }
    }
    c.draw_series(named.iter().map(|&i| {
        let p = &points[i];
        Text::new(
            p.name.clone(),
            (p.median_ms * 1.04, p.skin_mean * 1.015),
            ("sans-serif", 13),
        )
    }))?;
    c.configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .border_style(BLACK)
        .background_style(WHITE.mix(0.9))
        .draw()?;
    root.present()?;
    Ok(())
}

/// The settings' figures from a CSV this example wrote.
fn read_csv(path: &std::path::Path) -> Result<Vec<Measured>, Box<dyn Error>> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    text.lines()
        .skip(1)
        .enumerate()
        .map(|(i, line)| {
            let bad = |what: &str| format!("{} line {}: {what}", path.display(), i + 2);
            // the name may hold commas: the thirteen figures are the last fields
            let fields: Vec<&str> = line.rsplitn(14, ',').collect();
            if fields.len() != 14 {
                return Err(bad("expected 14 fields").into());
            }
            let f = |k: usize| fields[k].trim().parse::<f64>().map_err(|_| bad("not a number"));
            let b = |k: usize| fields[k].trim().parse::<bool>().map_err(|_| bad("not true or false"));
            Ok(Measured {
                name: fields[13].trim_matches('"').replace("\"\"", "\""),
                median_ms: f(12)?,
                skin_mean: f(11)?,
                skin_max: f(10)?,
                muscle_mean: f(9)?,
                iterations: f(8)? as usize,
                not_converged: f(7)? as usize,
                inverted: f(6)? as usize,
                skin_holes: f(5)? as usize,
                outside: f(4)? as usize,
                outside_mm: f(3)?,
                intersecting: f(2)? as usize,
                whole: b(1)?,
            })
        })
        .collect()
}

/// Writes `STEM.svg` and `STEM.png` (or says why not).
fn draw_charts(args: &Args, measured: &[Measured]) -> Result<(), Box<dyn Error>> {
    // plotters measures text with this font for both backends
    let (svg, png) = (args.out.with_extension("svg"), args.out.with_extension("png"));
    match std::fs::read(&args.font) {
        Ok(bytes) => {
            // plotters keeps the font for the process
            let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
            plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
                .map_err(|_| format!("{}: not a TrueType font", args.font.display()))?;
            chart(SVGBackend::new(&svg, (1000, 700)).into_drawing_area(), measured)?;
            chart(BitMapBackend::new(&png, (1000, 700)).into_drawing_area(), measured)?;
            println!("wrote {}, {}", svg.display(), png.display());
        }
        Err(e) => println!("no chart: font {}: {e} (pass --font)", args.font.display()),
    }
    Ok(())
}

fn main() -> Result<(), Box<dyn Error>> {
    let args = Args::parse();
    if let Some(csv) = &args.chart_from {
        return draw_charts(&args, &read_csv(csv)?);
    }
    let start = Instant::now();
    let shipped = HandModel::load(&args.model)?;
    let poses: Vec<NamedPose> = validation_poses()
        .into_iter()
        .filter(|p| args.poses.is_empty() || args.poses.contains(&p.name))
        .collect();
    let fine = handsim::procedural::generate_hand(1)?;
    let gt = GroundTruthSettings::default();
    // the scans, skin only away from the bones
    let margin = 1e-3;
    let folder = args.scans.as_deref().map(ScanFolder::load).transpose()?;
    if let Some(f) = &folder
        && (f.index.level_of_detail != 1 || f.index.frames != args.frames)
    {
        return Err(format!(
            "--scans holds level-{} scans with {} frames: pass --frames {} (level 1 is needed)",
            f.index.level_of_detail, f.index.frames, f.index.frames
        )
        .into());
    }
    let mut scans = Vec::new();
    for pose in &poses {
        let mut scan = match &folder {
            Some(f) => f.read_pose(&pose.name)?.1,
            None => {
                eprintln!("simulating the level-1 scan of {}", pose.name);
                let field = GroundTruthField::new(&fine, &gt)?;
                let settings = ScanSettings {
                    frames: args.frames,
                    ..Default::default()
                };
                simulate_scan(&fine, &field, pose, &settings)?.0
            }
        };
        skin_only(&mut scan, &fine, margin);
        scans.push(scan);
    }
    let mut level1: Option<HandModel> = None;
    let mut folders: Vec<HandModel> = Vec::new();
    let mut all = settings();
    for point in &args.model_point {
        let (name, dir) = point
            .split_once('=')
            .ok_or_else(|| format!("--model-point {point}: expected NAME=DIR"))?;
        folders.push(HandModel::load(std::path::Path::new(dir))?);
        all.push(Setting {
            name: name.to_string(),
            which: Which::Folder(folders.len() - 1),
            blend: Blend::LogEuclidean,
            runtime: RuntimeSettings::default(),
        });
    }
    let selected: Vec<Setting> = all
        .into_iter()
        .filter(|s| args.only.is_empty() || args.only.contains(&s.name))
        .collect();
    if selected.is_empty() {
        return Err(format!("no setting named {:?}", args.only).into());
    }
    println!(
        "{} settings x {} poses x {} frames; scans ready in {:.0} s",
        selected.len(),
        poses.len(),
        args.frames,
        start.elapsed().as_secs_f64()
    );
    println!(
        "{:28} {:>10} {:>10} {:>9} {:>12} {:>6} {:>5} {:>5} {:>6} {:>8} {:>8} {:>6}",
        "setting",
        "median ms",
        "skin mean",
        "skin max",
        "muscle mean",
        "its",
        "!conv",
        "inv",
        "holes",
        "outside",
        "deep mm",
        "x-pairs"
    );
    let mut measured = Vec::new();
    for s in &selected {
        let model = match s.which {
            Which::Shipped => shipped.clone(),
            Which::Examples(n) => with_examples(&shipped, n),
            Which::Level1 => level1
                .get_or_insert_with(|| handsim::groundtruth::shipped_model(1).expect("level 1 generates"))
                .clone(),
            Which::Folder(i) => folders[i].clone(),
        };
        let pose_space = HandPoseSpaceSettings {
            interpolation: InterpolationSettings {
                blend: s.blend,
                ..Default::default()
            },
            ..Default::default()
        };
        let mut m = Measured {
            name: s.name.to_string(),
            median_ms: 0.0,
            skin_mean: 0.0,
            skin_max: 0.0,
            muscle_mean: 0.0,
            iterations: 0,
            not_converged: 0,
            inverted: 0,
            skin_holes: 0,
            outside: 0,
            outside_mm: 0.0,
            intersecting: 0,
            whole: true,
        };
        let mut steps = Vec::new();
        for (pose, scan) in poses.iter().zip(&scans) {
            let source = Box::new(HandPoseSpace::new(&model, &pose_space)?);
            let (mut surfaces, run): (Vec<ScannedOrgan>, _) =
                runtime_surfaces(&model, source, pose, args.frames, &s.runtime)?;
            skin_only(&mut surfaces, &model, margin);
            let errors = organ_errors(&surfaces, scan);
            let (skin, muscle) = (
                summarize(&errors, &model, OrganKind::Envelope),
                summarize(&errors, &model, OrganKind::Muscle),
            );
            m.skin_mean += skin.0 / poses.len() as f64;
            m.skin_max = m.skin_max.max(skin.1);
            m.muscle_mean += muscle.0 / poses.len() as f64;
            m.iterations += run.newton_iterations;
            m.not_converged += usize::from(!run.converged);
            m.inverted = m.inverted.max(run.inverted_tets);
            if let Some(skin) = &run.skin {
                m.skin_holes = skin.topology.holes;
                m.outside = m.outside.max(skin.vertices_outside());
                m.outside_mm = m
                    .outside_mm
                    .max(1e3 * skin.outside.iter().map(|o| o.1).fold(0.0, f64::max));
                m.intersecting = m.intersecting.max(skin.intersecting);
                m.whole &= skin.is_whole();
            }
            steps.extend(run.step_seconds);
        }
        m.median_ms = 1e3 * median(&steps);
        println!(
            "{:28} {:>10.0} {:>10.3} {:>9.3} {:>12.3} {:>6} {:>5} {:>5} {:>6} {:>8} {:>8.2} {:>6}",
            m.name,
            m.median_ms,
            m.skin_mean,
            m.skin_max,
            m.muscle_mean,
            m.iterations,
            m.not_converged,
            m.inverted,
            m.skin_holes,
            m.outside,
            m.outside_mm,
            m.intersecting
        );
        measured.push(m);
    }
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    let csv = args.out.with_extension("csv");
    let mut f = std::io::BufWriter::new(std::fs::File::create(&csv)?);
    writeln!(
        f,
        "setting,median_ms,skin_mean_mm,skin_max_mm,muscle_mean_mm,newton_iterations,poses_not_converged,inverted_tets_max,skin_holes,outside_vertices_max,outside_deepest_mm,skin_intersecting_pairs_max,skin_whole,pareto"
    )?;
    let front = pareto(&measured);
    for (i, m) in measured.iter().enumerate() {
        writeln!(
            f,
            "\"{}\",{:.1},{:.4},{:.4},{:.4},{},{},{},{},{},{:.3},{},{},{}",
            m.name.replace('"', "\"\""),
            m.median_ms,
            m.skin_mean,
            m.skin_max,
            m.muscle_mean,
            m.iterations,
            m.not_converged,
            m.inverted,
            m.skin_holes,
            m.outside,
            m.outside_mm,
            m.intersecting,
            m.whole,
            front.contains(&i)
        )?;
    }
    f.flush()?;
    println!("wrote {}", csv.display());
    draw_charts(&args, &measured)?;
    println!(
        "Pareto front: {}; total {:.0} s",
        front
            .iter()
            .map(|&i| measured[i].name.as_str())
            .collect::<Vec<_>>()
            .join(" -> "),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}
