//! The report of `mmae eval paper`: markdown tables beside the paper's numbers, trajectory
//! plots and every result as JSON.

use super::Setting;
use super::{
    Controller, Group, NOISE_SIGMAS_M, PAPER_COMPLEX, PAPER_MISSING, PAPER_NOISE_BEST, PaperConfig, Results,
    SIMPLE_WORLDS, Section,
};
use crate::missing::{Missing, MissingIn, case_title};
use crate::plot;
use crate::shard::{self, Shard};
use crate::table::Table;
use crate::trial::{MIN_MEAN_SPEED_MPS, SUCCESS_AFTER_S, TrialRecord, pose_json, pose_text};
use anyhow::{Context, Result, anyhow};
use mmae_sim::World;
use mmae_sim::trial::MissingFrames;
use std::fmt::Write as _;
use std::path::Path;

/// A trial as a table cell: its time, `hit` if it ended in a wall, `slow` below the mean speed,
/// `✓` for a success.
fn cell(t: &TrialRecord) -> String {
    let mut s = format!("{:.1}", t.time_s);
    if t.collided() {
        s.push_str(" hit");
    }
    if t.mean_speed_mps < MIN_MEAN_SPEED_MPS {
        s.push_str(" slow");
    }
    if t.success {
        s.push_str(" ✓");
    }
    s
}

/// `k/n`, with the paper's number beside it when there is one.
fn successes_cell(k: usize, n: usize, paper: Option<usize>) -> String {
    match paper {
        Some(p) => format!("{k}/{n} (paper {p})"),
        None => format!("{k}/{n}"),
    }
}

fn legend() -> String {
    format!(
        "Cells give each trial's time in simulated seconds: to the first collision (`hit`) or to the cap. \
         `slow`: mean speed below {MIN_MEAN_SPEED_MPS} m/s. `✓`: a success, more than {SUCCESS_AFTER_S} s \
         before any collision at a mean speed of at least {MIN_MEAN_SPEED_MPS} m/s.\n"
    )
}

/// Every table of the report, as markdown.
pub(super) fn tables_markdown(r: &Results) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "{}", legend());
    for note in &r.notes {
        let _ = writeln!(md, "Note: {note}.\n");
    }
    simple_tables(r, &mut md);
    complex_table(r, &mut md);
    noise_tables(r, &mut md);
    missing_tables(r, &mut md);
    super::levers::table(r, &mut md);
    targets_table(r, &mut md);
    md
}

fn simple_tables(r: &Results, md: &mut String) {
    let runs: Vec<&Group> = r.groups.iter().filter(|g| g.setting.section == Section::Simple).collect();
    if runs.is_empty() {
        return;
    }
    let _ = writeln!(
        md,
        "## 1. Simple worlds\n\nEvery mode from every built-in start pose of the 2 m wide corridors, no noise. \
         The paper drove these corridors for up to 12 h without a collision and gives no table.\n"
    );
    let mut header = vec!["world".to_string(), "pose".to_string()];
    header.extend(Controller::PAPER.iter().map(|c| c.label().to_string()));
    let mut t = Table::new(header).left_aligned(2);
    for name in SIMPLE_WORLDS {
        let Some(w) = r.world_index(name) else { continue };
        let cols: Vec<Option<&Group>> = Controller::PAPER
            .iter()
            .map(|&c| r.find(|s| s.section == Section::Simple && !s.long_run && s.world == w && s.controller == c))
            .collect();
        let Some(first) = cols.iter().flatten().next() else { continue };
        for (k, pose) in first.setting.poses.iter().enumerate() {
            let mut row = vec![name.to_string(), pose_text(pose)];
            row.extend(cols.iter().map(|g| g.map_or(String::new(), |g| cell(&g.trials[k]))));
            t.row(row);
        }
        let mut row = vec![name.to_string(), "successes".to_string()];
        row.extend(
            cols.iter().map(|g| g.map_or(String::new(), |g| successes_cell(g.successes(), g.trials.len(), None))),
        );
        t.row(row);
    }
    md.push_str(&t.to_markdown());
    md.push('\n');

    let long: Vec<&Group> = runs.iter().copied().filter(|g| g.setting.long_run).collect();
    if long.is_empty() {
        return;
    }
    let hours = long[0].setting.cap_s / 3600.0;
    let _ = writeln!(md, "### Long runs: {hours} h of simulated time in the short corridor\n");
    let mut t = Table::new(["mode", "pose", "time h", "distance km", "mean speed m/s", "result"]).left_aligned(2);
    for g in long {
        let trial = &g.trials[0];
        let result = match (trial.collided(), trial.mean_speed_mps < MIN_MEAN_SPEED_MPS) {
            (true, _) => format!("collision after {:.1} s", trial.time_s),
            (false, true) => "reached the end, too slow".to_string(),
            (false, false) => "reached the end without a collision".to_string(),
        };
        t.row([
            g.setting.controller.label().to_string(),
            pose_text(&trial.pose),
            format!("{:.2}", trial.time_s / 3600.0),
            format!("{:.2}", trial.distance_m / 1000.0),
            format!("{:.3}", trial.mean_speed_mps),
            result,
        ]);
    }
    md.push_str(&t.to_markdown());
    md.push('\n');
}

fn complex_table(r: &Results, md: &mut String) {
    let cols: Vec<Option<&Group>> =
        Controller::PAPER.iter().map(|&c| r.find(|s| s.section == Section::Complex && s.controller == c)).collect();
    let Some(first) = cols.iter().flatten().next() else { return };
    let _ = writeln!(
        md,
        "## 2. Complex world (the paper's Table 2)\n\nThe paper's complex world (40 m x 40 m) from its ten start \
         poses, no noise.\n"
    );
    let mut header = vec!["#".to_string(), "pose".to_string()];
    header.extend(Controller::PAPER.iter().map(|c| c.label().to_string()));
    let mut t = Table::new(header).left_aligned(2);
    for (k, pose) in first.setting.poses.iter().enumerate() {
        let mut row = vec![(k + 1).to_string(), pose_text(pose)];
        row.extend(cols.iter().map(|g| g.map_or(String::new(), |g| cell(&g.trials[k]))));
        t.row(row);
    }
    let mut row = vec![String::new(), "successes".to_string()];
    row.extend(cols.iter().zip(PAPER_COMPLEX).map(|(g, p)| {
        g.map_or(String::new(), |g| {
            let full = g.trials.len() == mmae_sim::poses::PAPER_COMPLEX_POSES.len();
            successes_cell(g.successes(), g.trials.len(), full.then_some(p))
        })
    }));
    t.row(row);
    md.push_str(&t.to_markdown());
    md.push('\n');
}

fn noise_tables(r: &Results, md: &mut String) {
    if !r.groups.iter().any(|g| g.setting.section == Section::Noise) {
        return;
    }
    let _ = writeln!(
        md,
        "## 3. Laser noise (the paper's Table 3)\n\nGaussian noise of standard deviation sigma on every range \
         (clamped to 0..10 m), the same noise for every mode from the same pose. Successes per mode.\n"
    );
    let mut places = vec![("short", "short corridor")];
    if r.world_index("complex").is_some() {
        places.insert(0, ("complex", "complex world"));
    }
    for (name, title) in places {
        let Some(w) = r.world_index(name) else { continue };
        let mut header = vec!["sigma m".to_string()];
        header.extend(Controller::PAPER.iter().map(|c| c.label().to_string()));
        let mut t = Table::new(header);
        for sigma in NOISE_SIGMAS_M {
            let mut row = vec![sigma.to_string()];
            for c in Controller::PAPER {
                let g = r.find(|s| {
                    s.section == Section::Noise && s.world == w && s.controller == c && s.noise_sigma_m == sigma
                });
                row.push(g.map_or(String::new(), |g| successes_cell(g.successes(), g.trials.len(), None)));
            }
            t.row(row);
        }
        let _ = writeln!(md, "### {title}\n");
        md.push_str(&t.to_markdown());
        if let (true, Some((best, n))) = (name == "complex", noise_best(r, w)) {
            let _ = writeln!(md, "\nBest of this table: {best}/{n}; the paper's best: {PAPER_NOISE_BEST}/10.");
        }
        md.push('\n');
    }
}

/// The most successes of any mode and noise level in world `w`, and of how many trials.
fn noise_best(r: &Results, w: usize) -> Option<(usize, usize)> {
    r.groups
        .iter()
        .filter(|g| g.setting.section == Section::Noise && g.setting.world == w)
        .map(|g| (g.successes(), g.trials.len()))
        .max()
}

fn missing_tables(r: &Results, md: &mut String) {
    if !r.groups.iter().any(|g| g.setting.section == Section::Missing) {
        return;
    }
    let _ = writeln!(
        md,
        "## 4. Missing frames in the short corridor (the paper's Table 4)\n\n\
         Each case's cell is the trial from the first start pose, as the paper ran one trial per case; the \
         brackets count successes over all start poses. Frames missing from the network's input are zeros, the \
         value it was trained with for missing data.\n\n\
         - **window, engine alone**: the paper's experiment. The named slots of every window are empty; every \
         command goes to the motors.\n\
         - **stream**: a controller sees a stream of scans, in which a frame cannot be missing from one slot \
         only, since every frame that arrives passes through all five. So the scans of the named ticks of every \
         five are lost instead: each window misses as many frames as the case names, in every position in turn. \
         Oldest, middle and most recent then differ only in phase, as do the three-frame cases.\n\
         - **stream, dropout policy**: the same stream through the robot's controller core, whose runtime \
         policy stops the robot when more than 2 of the 5 frames are missing or the newest is missing twice in \
         a row, and drives again after 5 fresh scans. A stopped robot is safe but no success.\n"
    );
    let variants = [
        (MissingIn::Window, false, "window, engine alone (the paper's setting)"),
        (MissingIn::Stream, false, "stream, engine alone"),
        (MissingIn::Stream, true, "stream, controller core with the dropout policy"),
    ];
    for (missing_in, policy, title) in variants {
        let mut header = vec!["case".to_string()];
        header.extend(Controller::ALL.iter().map(|c| c.label().to_string()));
        let mut t = Table::new(header);
        let mut case_successes = [0usize; 4];
        let mut cases = 0;
        for case in MissingFrames::PAPER_CASES {
            let want = Missing::case(case, missing_in);
            let mut row = vec![case_title(case)];
            for (i, c) in Controller::ALL.iter().enumerate() {
                let g = r.find(|s| {
                    s.section == Section::Missing
                        && s.controller == *c
                        && s.missing == want
                        && s.dropout_policy == policy
                });
                row.push(g.map_or(String::new(), |g| {
                    case_successes[i] += usize::from(g.trials[0].success);
                    if g.trials.len() > 1 {
                        format!("{} ({}/{})", cell(&g.trials[0]), g.successes(), g.trials.len())
                    } else {
                        cell(&g.trials[0])
                    }
                }));
            }
            cases += 1;
            t.row(row);
        }
        let mut row = vec!["successes".to_string()];
        for (i, k) in case_successes.iter().enumerate() {
            let paper = (missing_in == MissingIn::Window && !policy).then(|| PAPER_MISSING.get(i).copied()).flatten();
            row.push(successes_cell(*k, cases, paper));
        }
        t.row(row);
        let _ = writeln!(md, "### {title}\n");
        md.push_str(&t.to_markdown());
        md.push('\n');
    }
}

/// Targets beyond the paper's results, against what this run measured.
fn targets_table(r: &Results, md: &mut String) {
    let mut t = Table::new(["target", "measured", "met"]).left_aligned(3);
    let mut add = |target: &str, measured: String, met: bool| {
        t.row([target.to_string(), measured, if met { "yes" } else { "no" }.to_string()]);
    };
    let simple: Vec<&Group> =
        r.groups.iter().filter(|g| g.setting.section == Section::Simple && !g.setting.long_run).collect();
    if !simple.is_empty() {
        let full = |t: &TrialRecord| !t.collided() && t.success;
        let (k, n) = simple
            .iter()
            .fold((0, 0), |(k, n), g| (k + g.trials.iter().filter(|t| full(t)).count(), n + g.trials.len()));
        add("every mode to the cap from every simple-world pose", format!("{k}/{n} trials"), k == n);
    }
    let long: Vec<&Group> = r.groups.iter().filter(|g| g.setting.long_run).collect();
    if !long.is_empty() {
        let ok = long.iter().filter(|g| !g.trials[0].collided() && g.trials[0].success).count();
        add("every mode through the long run", format!("{ok}/{} modes", long.len()), ok == long.len());
    }
    // Out of ten poses; a run limited to fewer poses is scaled, not passed.
    let complex: Vec<(usize, usize)> = r
        .groups
        .iter()
        .filter(|g| g.setting.section == Section::Complex)
        .map(|g| (g.successes(), g.trials.len()))
        .collect();
    if let (Some(&(best, n)), Some(&(worst, _))) = (complex.iter().max(), complex.iter().min()) {
        add("complex world: best mode >= 8/10", format!("{best}/{n}"), best * 10 >= 8 * n && n == 10);
        add("complex world: every mode >= 5/10", format!("worst {worst}/{n}"), worst * 10 >= 5 * n && n == 10);
    }
    if let Some(w) = r.world_index("complex") {
        let at_one = r
            .groups
            .iter()
            .filter(|g| g.setting.section == Section::Noise && g.setting.world == w && g.setting.noise_sigma_m == 1.0)
            .map(|g| (g.successes(), g.trials.len()))
            .max();
        if let Some((best, n)) = at_one {
            add("complex world, sigma 1.0 m: best mode >= 8/10", format!("{best}/{n}"), best >= 8 && n == 10);
        }
    }
    let window: Vec<(Controller, usize)> = Controller::ALL
        .iter()
        .map(|&c| {
            let k = r
                .groups
                .iter()
                .filter(|g| {
                    g.setting.section == Section::Missing
                        && g.setting.controller == c
                        && !g.setting.dropout_policy
                        && matches!(g.setting.missing, Missing::Window { .. })
                })
                .filter(|g| g.trials[0].success)
                .count();
            (c, k)
        })
        .collect();
    if r.groups.iter().any(|g| g.setting.section == Section::Missing) {
        let (c, best) = window.iter().copied().max_by_key(|&(_, k)| k).expect("four controllers");
        add("missing frames (window cases): best model 6/6", format!("{best}/6 ({})", c.label()), best == 6);
    }
    if t.to_markdown().lines().count() > 2 {
        let _ = writeln!(md, "## Beyond the paper: targets\n");
        md.push_str(&t.to_markdown());
        md.push('\n');
    }
}

/// Draws the plotted settings; returns (title, file name under the report) of each.
pub(super) fn write_plots(r: &Results, worlds: &[World], out: &Path) -> Result<Vec<(String, String)>> {
    let mut written = Vec::new();
    for g in r.groups.iter().filter(|g| g.setting.plot) {
        let s = &g.setting;
        let world = &worlds[s.world];
        let (name, title) = match s.section {
            _ if s.long_run => {
                (format!("long-run-{}", s.controller.key()), format!("long run, {}", s.controller.label()))
            }
            Section::Noise => (
                format!("noise-{}-{}-{}", s.noise_sigma_m, world.name, s.controller.key()),
                format!("{}, sigma {} m, {}", world.name, s.noise_sigma_m, s.controller.label()),
            ),
            _ => {
                (format!("{}-{}", world.name, s.controller.key()), format!("{}, {}", world.name, s.controller.label()))
            }
        };
        let file = format!("plots/{name}.png");
        plot::trajectories_png(&world.grid, &g.trials, &out.join(&file))?;
        written.push((title, file));
    }
    Ok(written)
}

pub(super) fn report_markdown(
    tables: &str,
    plots: &[(String, String)],
    args: &PaperConfig,
    weights: &Path,
    wall_s: f64,
) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# Closed-loop evaluation\n");
    let sections: Vec<String> = args.sections.iter().map(|s| format!("{s:?}").to_lowercase()).collect();
    let _ = writeln!(
        md,
        "Written by `mmae eval paper` (sections {}, cap {} s, long run {} h, poses per world {}, seed {}, \
         precision {}, robot {}) with the weights in `{}`, after Sergeant et al., *Multimodal deep autoencoders for \
         control of a mobile robot* (ACRA 2015). Wall time {:.0} s on {} threads. Every trial is \
         deterministic; `results.json` holds them all.\n",
        sections.join(","),
        args.cap,
        args.long_run_hours,
        if args.max_poses == 0 { "all".to_string() } else { args.max_poses.to_string() },
        args.seed,
        args.precision.name(),
        args.body,
        weights.display(),
        wall_s,
        match args.threads {
            0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
            n => n,
        },
    );
    md.push_str(tables);
    if !plots.is_empty() {
        let _ = writeln!(
            md,
            "## Trajectories\n\nOne colour per start pose, a green disc at the start, a red cross at a collision.\n"
        );
        for (title, file) in plots {
            let _ = writeln!(md, "- [{title}]({file})");
        }
    }
    md
}

pub(super) fn results_json(
    r: &Results,
    args: &PaperConfig,
    weights: &Path,
    levers: &super::levers::LeverModels,
) -> serde_json::Value {
    let groups: Vec<serde_json::Value> = r
        .groups
        .iter()
        .map(|g| {
            let s = &g.setting;
            let weights = match &s.lever {
                Some(l) => levers.models[l.model].path.display().to_string(),
                None => weights.join(s.controller.weights_file()).display().to_string(),
            };
            let mut group = serde_json::json!({
                "section": format!("{:?}", s.section).to_lowercase(),
                "lever": s.lever.as_ref().map(|l| l.row.clone()),
                "confidence_threshold": s.lever.as_ref().and_then(|l| l.confidence),
                "dynamics": s.lever.as_ref().is_some_and(|l| l.dynamics),
                "world": r.world_names[s.world],
                "controller": s.controller.key(),
                "mode": s.controller.mode().name(),
                "weights": weights,
                "noise_sigma_m": s.noise_sigma_m,
                "missing": s.missing.label(),
                "dropout_policy": s.dropout_policy,
                "cap_s": s.cap_s,
                "long_run": s.long_run,
                "successes": g.successes(),
            });
            group["trials"] = match args.shard {
                Some(_) => {
                    group["trials_in_setting"] = s.poses.len().into();
                    shard::indexed_trials(g.places.iter().copied().zip(g.trials.iter().map(TrialRecord::to_json)))
                        .into()
                }
                None => g.trials.iter().map(TrialRecord::to_json).collect(),
            };
            group
        })
        .collect();
    let complex_poses: Vec<serde_json::Value> = r
        .world_index("complex")
        .and_then(|w| r.find(|s| s.world == w))
        .map(|g| g.setting.poses.iter().map(pose_json).collect())
        .unwrap_or_default();
    let mut json = serde_json::json!({
        "settings": {
            "cap_s": args.cap,
            "long_run_hours": args.long_run_hours,
            "max_poses": args.max_poses,
            "seed": args.seed,
            "precision": args.precision.name(),
            "robot": args.body.name,
            "weights_dir": weights.display().to_string(),
            "success_after_s": SUCCESS_AFTER_S,
            "min_mean_speed_mps": MIN_MEAN_SPEED_MPS,
        },
        "paper": {
            "complex_successes_of_10": {"zci": PAPER_COMPLEX[0], "pgci": PAPER_COMPLEX[1], "smae": PAPER_COMPLEX[2]},
            "noise_best_of_10": PAPER_NOISE_BEST,
            "missing_successes_of_6": {"zci": PAPER_MISSING[0], "pgci": PAPER_MISSING[1], "smae": PAPER_MISSING[2]},
        },
        "complex_poses": complex_poses,
        "notes": r.notes,
        "groups": groups,
    });
    if let Some(shard) = args.shard {
        json["shard"] = shard.to_json(r.groups.iter().map(|g| g.setting.poses.len()).sum());
    }
    json
}

/// The README of a shard's report folder.
pub(super) fn shard_markdown(shard: Shard, trials: usize, of: usize, wall_s: f64) -> String {
    format!(
        "# Closed-loop evaluation, shard {shard}\n\n\
         Written by `mmae eval paper --shard {shard}`: {trials} of the run's {of} trials in {wall_s:.0} s wall time. \
         `results.json` holds them; `mmae eval merge` joins the results.json of all {} shards into the whole \
         run's report with its tables.\n",
        shard.count
    )
}

/// The README of merged shards: the tables after a header naming the run's settings.
pub(super) fn merged_markdown(tables: &str, merged: &serde_json::Value) -> String {
    let s = &merged["settings"];
    let mut md = String::new();
    let _ = writeln!(md, "# Closed-loop evaluation\n");
    let _ = writeln!(
        md,
        "Joined by `mmae eval merge` from the shards of one `mmae eval paper` run (cap {} s, long run {} h, \
         poses per world {}, seed {}, precision {}, robot {}) with the weights in `{}`, after Sergeant et al., \
         *Multimodal deep autoencoders for control of a mobile robot* (ACRA 2015). Every trial is deterministic; \
         `results.json` holds them all (trajectory plots need a run on one machine).\n",
        s["cap_s"],
        s["long_run_hours"],
        if s["max_poses"] == 0 { "all".to_string() } else { s["max_poses"].to_string() },
        s["seed"],
        s["precision"].as_str().unwrap_or("?"),
        s["robot"].as_str().unwrap_or("?"),
        s["weights_dir"].as_str().unwrap_or("?"),
    );
    md.push_str(tables);
    md
}

/// The results a report's results.json holds (without trajectories), to draw its tables again.
pub(super) fn results_of_json(v: &serde_json::Value) -> Result<Results> {
    let groups_json = v["groups"].as_array().context("results.json: no groups")?;
    let mut world_names: Vec<String> = Vec::new();
    let mut groups = Vec::new();
    for (k, g) in groups_json.iter().enumerate() {
        let bad = |what: &str| anyhow!("results.json: groups[{k}].{what} is missing or unknown");
        let text = |key: &str| g[key].as_str().ok_or_else(|| bad(key));
        let number = |key: &str| g[key].as_f64().ok_or_else(|| bad(key));
        let flag = |key: &str| g[key].as_bool().ok_or_else(|| bad(key));
        let section = [Section::Simple, Section::Complex, Section::Noise, Section::Missing, Section::Levers]
            .into_iter()
            .find(|s| format!("{s:?}").to_lowercase() == text("section").unwrap_or(""))
            .ok_or_else(|| bad("section"))?;
        let controller = Controller::ALL
            .into_iter()
            .find(|c| c.key() == text("controller").unwrap_or(""))
            .ok_or_else(|| bad("controller"))?;
        let world_name = text("world")?;
        let world = match world_names.iter().position(|w| w == world_name) {
            Some(w) => w,
            None => {
                world_names.push(world_name.to_string());
                world_names.len() - 1
            }
        };
        let missing = Missing::from_label(text("missing")?).ok_or_else(|| bad("missing"))?;
        let trials: Vec<TrialRecord> = g["trials"]
            .as_array()
            .ok_or_else(|| bad("trials"))?
            .iter()
            .map(TrialRecord::from_json)
            .collect::<Result<_>>()
            .with_context(|| format!("results.json: groups[{k}]"))?;
        let lever = match g["lever"].as_str() {
            Some(row) => Some(super::levers::LeverRun {
                row: row.to_string(),
                model: 0,
                confidence: g["confidence_threshold"].as_f64().map(|t| t as f32),
                dynamics: flag("dynamics")?,
            }),
            None => None,
        };
        let setting = Setting {
            section,
            world,
            controller,
            noise_sigma_m: number("noise_sigma_m")?,
            missing,
            dropout_policy: flag("dropout_policy")?,
            cap_s: number("cap_s")?,
            poses: trials.iter().map(|t| t.pose).collect(),
            plot: false,
            long_run: flag("long_run")?,
            lever,
        };
        let places = (0..trials.len()).collect();
        groups.push(Group { setting, trials, places });
    }
    let notes = v["notes"].as_array().map(|n| n.iter().filter_map(|s| s.as_str().map(String::from)).collect());
    Ok(Results { world_names, groups, notes: notes.unwrap_or_default() })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trial::is_success;
    use mmae_sim::Pose;
    use mmae_sim::trial::TrialEnd;

    fn record(time_s: f64, end: TrialEnd, speed: f64) -> TrialRecord {
        TrialRecord {
            pose: Pose::default(),
            time_s,
            end,
            distance_m: time_s * speed,
            mean_speed_mps: speed,
            success: is_success(time_s, speed),
            turn_reversals_per_min: 0.0,
            trajectory: Vec::new(),
            safety_limited_ticks: 0,
        }
    }

    #[test]
    fn cells_mark_hits_slowness_and_successes() {
        assert_eq!(cell(&record(600.0, TrialEnd::Cap, 0.3)), "600.0 ✓");
        assert_eq!(cell(&record(132.46, TrialEnd::Collision, 0.3)), "132.5 hit ✓");
        assert_eq!(cell(&record(12.0, TrialEnd::Collision, 0.3)), "12.0 hit");
        assert_eq!(cell(&record(600.0, TrialEnd::Cap, 0.0)), "600.0 slow");
        assert_eq!(successes_cell(3, 10, Some(6)), "3/10 (paper 6)");
        assert_eq!(successes_cell(5, 5, None), "5/5");
    }
}
