//! `handsim fit` (part of the `handsim` binary, not of the library): fits
//! every (muscle, example pose) of a hand asset folder with
//! [`handsim::fit::run_jobs`] and writes the fitted strains, or one shard's
//! outputs, or merges shard outputs; progress bars on stderr, the summary
//! table on stdout.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use handsim::fit::{
    FitEvent, FitOutcome, FitPlan, FitReport, FitSettings, FitStart, ScanSource, ScanTargets, Shard, ShardRecord,
    apply_fits, model_fingerprint, read_shards, run_jobs, write_shard,
};
use handsim::model::{HandModel, write_json};
use indicatif::{ProgressBar, ProgressStyle};

/// The options of `handsim fit`.
#[derive(clap::Args)]
pub struct FitArgs {
    /// The hand asset folder (with manifest.json) to fit.
    pub model: PathBuf,
    /// Write the fitted model (and fit_report.json) here instead of back into MODEL.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Fit only this muscle (repeat for several; default: every muscle).
    #[arg(long = "organ", value_name = "NAME")]
    pub organs: Vec<String>,
    /// Fit only at this example pose (repeat for several; default: every example pose).
    #[arg(long = "pose", value_name = "NAME")]
    pub poses: Vec<String>,
    /// Run only shard i of n (0-based, e.g. `--shard $SLURM_ARRAY_TASK_ID/8`): a contiguous
    /// block of the selected jobs; its outputs go to --partial-out, merge them with --merge.
    #[arg(long, value_name = "i/n", requires = "partial_out", value_parser = clap::value_parser!(Shard))]
    pub shard: Option<Shard>,
    /// Folder for the per-job outputs of this run (several shards may share it); the model is not changed.
    #[arg(long, value_name = "DIR")]
    pub partial_out: Option<PathBuf>,
    /// Merge the shard outputs in these folders into the model instead of fitting.
    #[arg(long, value_name = "DIR", num_args = 1.., conflicts_with_all = ["shard", "partial_out", "organs", "poses", "scans", "list"])]
    pub merge: Vec<PathBuf>,
    /// Read the scans from this folder (as `handsim scans` writes it) instead of simulating them.
    #[arg(long, value_name = "DIR")]
    pub scans: Option<PathBuf>,
    /// Level of detail of the simulated scans (default: the model's + 1).
    #[arg(long, conflicts_with = "scans")]
    pub scan_lod: Option<u8>,
    /// Frames from the neutral pose of each simulated scan.
    #[arg(long, default_value_t = 4, conflicts_with = "scans")]
    pub scan_frames: usize,
    /// Cache folder of the simulated scans (default: MODEL/scans, or PARTIAL_OUT/scans-<i>-of-<n> for a shard).
    #[arg(long, value_name = "DIR", conflicts_with = "scans")]
    pub scan_cache: Option<PathBuf>,
    /// Worker threads (default: every core).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Where each strain fit starts: `best` (the seed's Eq. 2 contraction guess, unless the
    /// identity's equilibrium is closer to the scan), `eq2`, or `identity`.
    #[arg(long, value_parser = ["best", "eq2", "identity"], default_value = "best")]
    pub start: String,
    /// Largest stretch of a fitted strain: every eigenvalue of F_p is kept in [1/S, S].
    #[arg(long, value_name = "S", default_value_t = 2.0)]
    pub max_stretch: f64,
    /// Print the selected jobs (of this shard) and exit.
    #[arg(long)]
    pub list: bool,
}

/// Runs `handsim fit`.
pub fn fit(args: FitArgs) -> Result<bool, Box<dyn std::error::Error + Send + Sync>> {
    let threads = args.threads.unwrap_or(0);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
    pool.install(|| run(&args, pool.current_num_threads()))
}

fn run(args: &FitArgs, threads: usize) -> Result<bool, Box<dyn std::error::Error + Send + Sync>> {
    let clock = Instant::now();
    let mut model = HandModel::load(&args.model)?;
    let out = args.out.clone().unwrap_or_else(|| args.model.clone());
    let poses = handsim::fit::model_example_poses(&model);
    let fingerprint = model_fingerprint(&model, &poses);
    if !args.merge.is_empty() {
        let merged = read_shards(&model, &args.merge)?;
        eprintln!(
            "merging {} shards ({} jobs) into {}",
            merged.records.len(),
            merged.outcomes.len(),
            out.display()
        );
        let plan = FitPlan::new(&model, &[], &[])?;
        let first = &merged.records[0].1;
        let report = FitReport::new(
            fingerprint,
            first.scans.clone(),
            first.settings.clone(),
            merged.records.iter().map(|(_, r)| r.seconds).collect(),
            &merged.outcomes,
            &plan.left_at_identity,
        );
        return write_model(&args.model, &mut model, &poses, &merged.outcomes, &report, &out);
    }
    let plan = FitPlan::new(&model, &args.organs, &args.poses)?;
    let shard = args.shard.unwrap_or(Shard::WHOLE);
    let jobs = plan.shard(shard);
    if args.list {
        println!(
            "{} jobs ({} fields) selected; shard {shard}: {} jobs ({} fields)",
            plan.jobs.len(),
            FitPlan::fields_of(&plan.jobs),
            jobs.len(),
            FitPlan::fields_of(jobs)
        );
        for j in jobs {
            println!("{j}");
        }
        return Ok(true);
    }
    let settings = FitSettings {
        start: match args.start.as_str() {
            "identity" => FitStart::Identity,
            "eq2" => FitStart::Eq2,
            _ => FitStart::Best,
        },
        ..FitSettings::default()
    };
    if !(args.max_stretch.is_finite() && args.max_stretch > 1.0) {
        return Err(format!(
            "--max-stretch must be a finite number above 1, not {}",
            args.max_stretch
        )
        .into());
    }
    let mut settings = settings;
    settings.strain.stretch_range = (1.0 / args.max_stretch, args.max_stretch);
    let source = match &args.scans {
        Some(dir) => ScanSource::Folder(dir.clone()),
        None => ScanSource::Simulate {
            level: args.scan_lod.unwrap_or(model.level_of_detail + 1),
            frames: args.scan_frames,
            cache: Some(args.scan_cache.clone().unwrap_or_else(|| match &args.partial_out {
                Some(dir) => dir.join(format!("scans-{}", shard.tag())),
                None => args.model.join("scans"),
            })),
        },
    };
    let needed = plan.poses_of(jobs);
    eprintln!(
        "{}: {} jobs for {} (muscle, example pose) fields ({} muscles x {} example poses selected{}; a job fits \
         the poses that a muscle's pose space cannot tell apart together), {} threads; scans: {}",
        args.model.display(),
        jobs.len(),
        FitPlan::fields_of(jobs),
        {
            let mut o: Vec<usize> = plan.jobs.iter().map(|j| j.organ).collect();
            o.dedup();
            o.sort_unstable();
            o.dedup();
            o.len()
        },
        plan.poses_of(&plan.jobs).len(),
        if shard == Shard::WHOLE {
            String::new()
        } else {
            format!("; shard {shard}")
        },
        threads,
        source.describe()
    );
    // the scans
    let scans = {
        let bar = ProgressBar::new(needed.len() as u64);
        bar.set_style(ProgressStyle::with_template(
            "scans {bar:30} {pos}/{len}, {elapsed} elapsed {msg}",
        )?);
        let running = Mutex::new(Vec::<String>::new());
        let events = |e: FitEvent<'_>| match e {
            FitEvent::ScanStarted { pose } => {
                let mut r = running.lock().expect("progress lock");
                r.push(pose.to_string());
                bar.set_message(format!("simulating {}", r.join(", ")));
            }
            FitEvent::ScanRead { pose } => {
                say(&bar, format!("scan of '{pose}': read"));
                bar.inc(1);
            }
            FitEvent::ScanFinished { report } => {
                let mut r = running.lock().expect("progress lock");
                r.retain(|p| p != &report.pose);
                bar.set_message(format!("simulating {}", r.join(", ")));
                say(
                    &bar,
                    format!(
                        "scan of '{}' simulated: {} Newton iterations, residual {:.1e} N{}, {} inverted tets, {:.1} s",
                        report.pose,
                        report.newton_iterations,
                        report.residual_inf,
                        if report.converged { "" } else { " (not converged)" },
                        report.inverted_tets,
                        report.seconds
                    ),
                );
                bar.inc(1);
            }
            _ => {}
        };
        if let ScanSource::Simulate { level, cache, .. } = &source {
            eprintln!(
                "simulating the scans with the hidden ground truth on the level-{level} hand (cached in {})",
                cache.as_ref().map_or("nowhere".into(), |c| c.display().to_string())
            );
        }
        let scans = ScanTargets::prepare(&model, &needed, &source, &events)?;
        bar.finish_and_clear();
        scans
    };
    let scan_seconds = clock.elapsed().as_secs_f64();
    // the jobs
    let bar = ProgressBar::new(jobs.len() as u64);
    bar.set_style(ProgressStyle::with_template(
        "fit {bar:30} {pos}/{len} jobs, {elapsed} elapsed, ETA {eta} {wide_msg}",
    )?);
    let running = Mutex::new(Vec::<(String, String)>::new());
    let show = |r: &[(String, String)]| {
        bar.set_message(
            r.iter()
                .map(|(j, s)| format!("{j}: {s}"))
                .collect::<Vec<_>>()
                .join(" | "),
        );
    };
    let events = |e: FitEvent<'_>| match e {
        FitEvent::JobStarted { job } => {
            let mut r = running.lock().expect("progress lock");
            r.push((job.to_string(), "Eq. 2".into()));
            show(&r);
        }
        FitEvent::JobIteration { job, iteration } => {
            let mut r = running.lock().expect("progress lock");
            let name = job.to_string();
            if let Some(x) = r.iter_mut().find(|x| x.0 == name) {
                x.1 = format!(
                    "objective {:.3e}, error {:.3} mm",
                    iteration.objective,
                    0.5e3 * (iteration.error.mean + iteration.reverse_error.mean)
                );
            }
            show(&r);
        }
        FitEvent::JobFinished { job, result } => {
            let mut r = running.lock().expect("progress lock");
            let name = job.to_string();
            r.retain(|x| x.0 != name);
            show(&r);
            match result {
                Ok(rep) => say(
                    &bar,
                    format!(
                        "{name}: {:.3} -> {:.3} mm in {:.1} s",
                        rep.before.mean_mm(),
                        rep.after.mean_mm(),
                        rep.seconds.total
                    ),
                ),
                Err(e) => say(&bar, format!("{name}: FAILED: {e}")),
            }
            bar.inc(1);
        }
        _ => {}
    };
    let results = run_jobs(&model, &plan.poses, jobs, &scans, &settings, &events);
    bar.finish_and_clear();
    let outcomes = FitOutcome::from_results(jobs, results);
    let seconds = clock.elapsed().as_secs_f64();
    eprintln!(
        "{} jobs in {seconds:.1} s (scans {scan_seconds:.1} s, fits {:.1} s)",
        jobs.len(),
        seconds - scan_seconds
    );
    let report = FitReport::new(
        fingerprint.clone(),
        source.describe(),
        settings.describe(),
        vec![seconds],
        &outcomes,
        &plan.left_at_identity,
    );
    if let Some(dir) = &args.partial_out {
        let record = ShardRecord {
            format: handsim::fit::job::output::SHARD_FORMAT.into(),
            version: handsim::fit::job::output::FIT_FORMAT_VERSION,
            model: fingerprint,
            index: shard.index,
            count: shard.count,
            selection: plan.jobs.iter().map(Into::into).collect(),
            jobs: jobs.iter().map(Into::into).collect(),
            scans: source.describe(),
            settings: settings.describe(),
            threads,
            seconds,
        };
        let path = write_shard(dir, shard, &outcomes, record)?;
        println!("{}", report.table());
        println!(
            "shard {shard} written to {} ({}); merge the shards with `handsim fit {} --merge {}`",
            dir.display(),
            path.display(),
            args.model.display(),
            dir.display()
        );
        return Ok(report.failed.is_empty());
    }
    write_model(&args.model, &mut model, &plan.poses, &outcomes, &report, &out)
}

/// Copies the asset folder `from` to `to`, byte for byte, without the scans
/// cached in it and without its fit report.
fn copy_model_folder(from: &Path, to: &Path) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
    std::fs::create_dir_all(to).map_err(|e| format!("{}: {e}", to.display()))?;
    for entry in std::fs::read_dir(from).map_err(|e| format!("{}: {e}", from.display()))? {
        let entry = entry?;
        let name = entry.file_name();
        if name == "scans" || name == "fit_report.json" {
            continue;
        }
        let (src, dst) = (entry.path(), to.join(&name));
        if entry.file_type()?.is_dir() {
            copy_model_folder(&src, &dst)?;
        } else {
            std::fs::copy(&src, &dst).map_err(|e| format!("{} -> {}: {e}", src.display(), dst.display()))?;
        }
    }
    Ok(())
}

/// Prints `line` above the bar, or to stderr when the bar is hidden (not a terminal).
fn say(bar: &ProgressBar, line: String) {
    if bar.is_hidden() {
        eprintln!("{line}");
    } else {
        bar.println(line);
    }
}

/// Writes the fitted strains of `outcomes` into `model` and its pose space
/// into `out` (first a copy of the folder `model_dir`, unless it is that
/// folder: the other files stay byte for byte), with `fit_report.json`;
/// prints the table; false if a job failed.
fn write_model(
    model_dir: &Path,
    model: &mut HandModel,
    poses: &[handsim::skeleton::NamedPose],
    outcomes: &[FitOutcome],
    report: &FitReport,
    out: &Path,
) -> Result<bool, Box<dyn std::error::Error + Send + Sync>> {
    apply_fits(model, poses, outcomes)?;
    let same = |a: &Path, b: &Path| match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if !same(model_dir, out) {
        copy_model_folder(model_dir, out)?;
    }
    model.save_pose_space(out)?;
    write_json(&out.join("fit_report.json"), report)?;
    println!("{}", report.table());
    let ps = model
        .pose_space
        .as_ref()
        .expect("apply_fits gives the model a pose space");
    println!(
        "wrote {} ({} fitted strain fields; pose-space source '{}') and {}",
        out.join("manifest.json").display(),
        report.jobs.len(),
        ps.origin.name(),
        out.join("fit_report.json").display()
    );
    if !report.failed.is_empty() {
        eprintln!(
            "{} jobs failed: their strains were left as they were (see fit_report.json)",
            report.failed.len()
        );
    }
    Ok(report.failed.is_empty())
}
