//! `fit_report.json`, written by `handsim fit` beside the manifest: per
//! organ and pose the iterations, the time, the surface error before and
//! after and the clamped strains, the failures, the organs left at the
//! identity, and a summary; and the same as a markdown table for the
//! terminal ([`FitReport::table`]).

use serde::{Deserialize, Serialize};

use super::output::{FIT_FORMAT_VERSION, FitOutcome, REPORT_FORMAT};
use super::run::{JobReport, MemberReport, SurfaceErrorMm};

/// A job that failed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FailedJob {
    /// Organ.
    pub organ: String,
    /// The example poses of its node.
    pub poses: Vec<String>,
    /// Why.
    pub error: String,
}

/// An organ that is not fitted.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct UnfittedOrgan {
    /// Organ.
    pub organ: String,
    /// Why its strain stays the identity.
    pub reason: String,
}

/// Medians and extremes over the fitted jobs (times) and over the fitted
/// (organ, example pose) fields (errors).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FitSummary {
    /// Jobs selected.
    pub jobs: usize,
    /// Jobs fitted.
    pub fitted: usize,
    /// Jobs failed.
    pub failed: usize,
    /// (organ, example pose) fields fitted (a job fits its node's poses).
    pub fields: usize,
    /// Sum of the jobs' wall times, s.
    pub job_seconds_total: f64,
    /// Median job wall time, s.
    pub job_seconds_median: f64,
    /// Largest job wall time, s.
    pub job_seconds_max: f64,
    /// Mean over the fields of the symmetric mean surface error under the identity strain, mm.
    pub identity_mean_mm: f64,
    /// The same at the start of the fit, mm.
    pub before_mean_mm: f64,
    /// The same after the fit, mm.
    pub after_mean_mm: f64,
    /// The largest field's symmetric mean after the fit, mm.
    pub after_worst_mean_mm: f64,
    /// The largest distance after the fit over all fields, mm.
    pub after_max_mm: f64,
    /// Fields whose symmetric mean after the fit is at most 0.3 mm.
    pub fields_under_0_3_mm: usize,
    /// Jobs with tets at a stretch bound at the end.
    pub jobs_at_bound: usize,
    /// Tets at a stretch bound at the end, over all jobs.
    pub tets_at_bound: usize,
}

/// `fit_report.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FitReport {
    /// [`REPORT_FORMAT`].
    pub format: String,
    /// [`FIT_FORMAT_VERSION`].
    pub version: u32,
    /// Fingerprint of the model fitted.
    pub model: String,
    /// Where the scans came from.
    pub scans: String,
    /// The fit settings.
    pub settings: String,
    /// Shards the jobs ran in (1: one process).
    pub shards: usize,
    /// Wall time of each shard (or of the one run), s, scans included.
    pub shard_seconds: Vec<f64>,
    /// Summary over the jobs.
    pub summary: FitSummary,
    /// Every fitted job, in job order.
    pub jobs: Vec<JobReport>,
    /// Every failed job.
    pub failed: Vec<FailedJob>,
    /// Organs not fitted.
    pub left_at_identity: Vec<UnfittedOrgan>,
}

impl FitReport {
    /// The report of `outcomes`.
    pub fn new(
        model: String,
        scans: String,
        settings: String,
        shard_seconds: Vec<f64>,
        outcomes: &[FitOutcome],
        left_at_identity: &[(String, String)],
    ) -> Self {
        let jobs: Vec<JobReport> = outcomes
            .iter()
            .filter_map(|o| o.result.as_ref().ok().map(|(_, r)| r.clone()))
            .collect();
        let failed: Vec<FailedJob> = outcomes
            .iter()
            .filter_map(|o| {
                o.result.as_ref().err().map(|e| FailedJob {
                    organ: o.job.organ_name.clone(),
                    poses: o.job.pose_names.clone(),
                    error: e.clone(),
                })
            })
            .collect();
        let members: Vec<&MemberReport> = jobs.iter().flat_map(|j| &j.members).collect();
        let n = members.len().max(1) as f64;
        let mean = |f: &dyn Fn(&MemberReport) -> f64| members.iter().map(|m| f(m)).sum::<f64>() / n;
        let max = |f: &dyn Fn(&MemberReport) -> f64| members.iter().map(|m| f(m)).fold(0.0, f64::max);
        let mut seconds: Vec<f64> = jobs.iter().map(|j| j.seconds.total).collect();
        seconds.sort_by(f64::total_cmp);
        let summary = FitSummary {
            jobs: outcomes.len(),
            fitted: jobs.len(),
            failed: failed.len(),
            fields: members.len(),
            job_seconds_total: seconds.iter().sum(),
            job_seconds_median: median(&seconds),
            job_seconds_max: seconds.last().copied().unwrap_or(0.0),
            identity_mean_mm: mean(&|j| j.identity.mean_mm()),
            before_mean_mm: mean(&|j| j.before.mean_mm()),
            after_mean_mm: mean(&|j| j.after.mean_mm()),
            after_worst_mean_mm: max(&|j| j.after.mean_mm()),
            after_max_mm: max(&|j| j.after.max_mm()),
            fields_under_0_3_mm: members.iter().filter(|m| m.after.mean_mm() <= 0.3).count(),
            jobs_at_bound: jobs.iter().filter(|j| j.tets_at_bound > 0).count(),
            tets_at_bound: jobs.iter().map(|j| j.tets_at_bound).sum(),
        };
        Self {
            format: REPORT_FORMAT.into(),
            version: FIT_FORMAT_VERSION,
            model,
            scans,
            settings,
            shards: shard_seconds.len(),
            shard_seconds,
            summary,
            jobs,
            failed,
            left_at_identity: left_at_identity
                .iter()
                .map(|(organ, reason)| UnfittedOrgan {
                    organ: organ.clone(),
                    reason: reason.clone(),
                })
                .collect(),
        }
    }

    /// The per-job table and the summary, markdown.
    pub fn table(&self) -> String {
        let mut s = String::new();
        s.push_str(
            "surface error: symmetric mean / max, mm (organ to scan and scan to organ; a job of several \
             poses: pooled, then per pose); iterations: outer / Gauss-Newton steps / CG / Newton; at \
             bound: tets at a stretch bound at the end / clamped at least once\n\n",
        );
        s.push_str(
            "| organ | poses | tets | start | iterations | time s | identity | before | after | stretch | at bound |\n",
        );
        s.push_str("|---|---|---|---|---|---|---|---|---|---|---|\n");
        let e = |x: &SurfaceErrorMm| format!("{:.3} / {:.3}", x.mean_mm(), x.max_mm());
        for j in &self.jobs {
            s.push_str(&format!(
                "| {} | {} | {} | {} | {}/{}/{}/{} | {:.2} | {} | {} | {} | {:.2}–{:.2} | {}/{} |\n",
                j.organ,
                j.poses.join("+"),
                j.tets,
                if j.start == "eq2" { "Eq. 2" } else { "identity" },
                j.outer_iterations,
                j.steps,
                j.cg_iterations,
                j.newton_iterations,
                j.seconds.total,
                e(&j.identity),
                e(&j.before),
                e(&j.after),
                j.stretch_range[0],
                j.stretch_range[1],
                j.tets_at_bound,
                j.clamped_tets
            ));
            if j.members.len() > 1 {
                for m in &j.members {
                    s.push_str(&format!(
                        "| | {} | | | | | {} | {} | {} | | |\n",
                        m.pose,
                        e(&m.identity),
                        e(&m.before),
                        e(&m.after)
                    ));
                }
            }
        }
        for f in &self.failed {
            s.push_str(&format!(
                "| {} | {} | FAILED: {} |\n",
                f.organ,
                f.poses.join("+"),
                f.error
            ));
        }
        let m = &self.summary;
        s.push_str(&format!(
            "\n{} of {} jobs fitted ({} failed; {} (organ, example pose) fields) in {} shard(s), {:.1} s wall \
             ({:.1} s of job time; per job median {:.2} s, max {:.2} s)\n",
            m.fitted,
            m.jobs,
            m.failed,
            m.fields,
            self.shards,
            self.shard_seconds.iter().copied().fold(0.0, f64::max),
            m.job_seconds_total,
            m.job_seconds_median,
            m.job_seconds_max
        ));
        s.push_str(&format!(
            "surface error at the example poses, mean over the fields of the symmetric mean: identity {:.3} mm, \
             start {:.3} mm, fitted {:.3} mm (worst field {:.3} mm; {} of {} fields at most 0.3 mm; largest \
             distance {:.3} mm); {} jobs with {} tets at a stretch bound\n",
            m.identity_mean_mm,
            m.before_mean_mm,
            m.after_mean_mm,
            m.after_worst_mean_mm,
            m.fields_under_0_3_mm,
            m.fields,
            m.after_max_mm,
            m.jobs_at_bound,
            m.tets_at_bound
        ));
        if !self.left_at_identity.is_empty() {
            s.push_str(&format!(
                "not fitted (identity strain): {} organs ({}): the ground truth is the identity there\n",
                self.left_at_identity.len(),
                self.left_at_identity
                    .iter()
                    .map(|u| u.organ.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        }
        s
    }
}

fn median(sorted: &[f64]) -> f64 {
    match sorted.len() {
        0 => 0.0,
        n if n % 2 == 1 => sorted[n / 2],
        n => 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]),
    }
}
