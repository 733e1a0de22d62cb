//! A soak campaign that survives its process: the journal written as each episode is scored, a
//! campaign stopped after k episodes (as a kill leaves it) or cut to k lines and a torn one,
//! resumed to the reports an uninterrupted campaign writes; a torn last line dropped, corruption
//! before it refused by line, and a resume against another campaign refused naming what differs.
//! Each campaign runs in-process: its rig here, zenoh on loopback with multicast scouting off,
//! lockstep, short episodes.

use std::path::Path;

use flywheel_hil::app::net::ZenohArgs;
use flywheel_hil::app::soak::{soak_job, Rigs, SoakArgs};
use flywheel_hil::app::RigSource;
use flywheel_hil::soak::journal::{self, Line};
use flywheel_hil::soak::SoakReport;

/// The fields of `soak.json` that belong to the run's wall clock, not to its scores.
const WALL_CLOCK: [&str; 3] = ["wall_time_s", "rss_start_mb", "rss_end_mb"];

const CAMPAIGN: &str = "seed = 11\nepisodes = 5\nfault_free_share = 0.25\n\
    [start]\nstate = \"levitated\"\nspeed_rev_per_min = 40000.0\n\
    [timing]\nonset_window_s = [0.02, 0.04]\nrun_on_s = 0.03\n\
    [[fault]]\nkind = \"mb_failure\"\nweight = 1.0\nwhich = [\"all\", \"top\"]\nfailure = [\"power_loss\", \"trip\"]\nstuck_voltage_v = [0.0, 0.0]\n\
    [[fault]]\nkind = \"side_load\"\nweight = 1.0\nbearing = [\"top\", \"bottom\"]\naxis = [\"x\", \"y\"]\nforce_n = [20.0, 60.0]\n";

/// What a test asks `soak` for, as the command line would.
#[derive(Default, Clone)]
struct Opts<'a> {
    campaign: Option<&'a Path>,
    episodes: Option<u32>,
    seed: Option<u64>,
    set: Vec<String>,
    resume: bool,
    stop_after: Option<u64>,
}

fn soak(out: &Path, o: Opts<'_>) -> anyhow::Result<SoakReport> {
    let src = RigSource { config: None, set: o.set.clone() };
    let a = SoakArgs {
        rigs: Rigs::Here,
        for_minutes: None,
        campaign: o.campaign,
        episodes: o.episodes,
        seed: o.seed,
        mode: None,
        detector: None,
        expect: &[],
        out,
        progress: false,
        resume: o.resume,
        stop_after: o.stop_after,
        lease_s: None,
    };
    // No endpoint, no config file: a peer on loopback with multicast scouting off.
    soak_job(&src, &ZenohArgs::default(), a)
}

fn campaign_file(dir: &Path, text: &str) -> std::path::PathBuf {
    let p = dir.join("campaign.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// `soak.json` without the wall-clock fields (each must be there).
fn deterministic(dir: &Path) -> serde_json::Value {
    let mut v = json(&dir.join("soak.json"));
    for k in WALL_CLOCK {
        assert!(v.as_object_mut().unwrap().remove(k).is_some(), "soak.json has `{k}`");
    }
    v
}

fn journal_lines(dir: &Path) -> Vec<String> {
    std::fs::read_to_string(journal::path_in(dir)).unwrap().lines().map(str::to_string).collect()
}

fn assert_same_campaign(a: &Path, ra: &SoakReport, b: &Path, rb: &SoakReport) {
    assert_eq!(deterministic(a), deterministic(b), "soak.json but for the wall clock");
    assert_eq!(json(&a.join("episodes.json")), json(&b.join("episodes.json")), "every episode record");
    assert_eq!(ra.records, rb.records, "the same alarms at the same ticks");
    assert_eq!(ra.digests, rb.digests, "the same end states, bit for bit");
    assert_eq!(ra.ran_on, rb.ran_on);
}

#[test]
fn a_campaign_stopped_after_k_episodes_or_cut_with_a_torn_line_resumes_to_the_uninterrupted_reports() {
    let tmp = tempfile::tempdir().unwrap();
    let c = campaign_file(tmp.path(), CAMPAIGN);
    let opts = Opts { campaign: Some(&c), ..Opts::default() };

    // Uninterrupted.
    let whole = tmp.path().join("whole");
    let rw = soak(&whole, opts.clone()).unwrap();
    assert_eq!((rw.episodes, rw.planned_episodes), (5, 5));
    let lines = journal_lines(&whole);
    assert_eq!(lines.len(), 1 + 5 + 1, "header, one line per episode, end");
    let j = journal::read(&journal::path_in(&whole)).unwrap();
    assert!(j.ended && j.torn.is_none());
    assert_eq!(j.scored.iter().map(|s| s.episode).collect::<Vec<_>>(), [0, 1, 2, 3, 4]);
    assert_eq!((j.header.seed, j.header.episodes), (11, 5));

    // Stopped after 2 episodes: the journal holds them and no report is written, as after a
    // kill; the resume runs the other 3 and writes what the uninterrupted campaign wrote.
    let stopped = tmp.path().join("stopped");
    let partial = soak(&stopped, Opts { stop_after: Some(2), ..opts.clone() }).unwrap();
    assert_eq!(partial.episodes, 2);
    assert!(!stopped.join("soak.json").exists() && !stopped.join("episodes.json").exists());
    let j = journal::read(&journal::path_in(&stopped)).unwrap();
    assert_eq!((j.scored.len(), j.ended), (2, false));
    // No --campaign on the resume: the journal holds it.
    let rs = soak(&stopped, Opts { resume: true, ..Opts::default() }).unwrap();
    assert_eq!(rs.episodes, 5);
    assert_same_campaign(&whole, &rw, &stopped, &rs);
    let j = journal::read(&journal::path_in(&stopped)).unwrap();
    assert_eq!(j.scored.iter().map(|s| s.episode).collect::<Vec<_>>(), [0, 1, 2, 3, 4], "each once");

    // The uninterrupted journal cut after 3 episodes, with half of the fourth's line (no
    // newline): the torn line is dropped and its episode runs again.
    let cut = tmp.path().join("cut");
    std::fs::create_dir_all(&cut).unwrap();
    let torn = &lines[4][..lines[4].len() / 2];
    std::fs::write(journal::path_in(&cut), format!("{}\n{torn}", lines[..4].join("\n"))).unwrap();
    let rc = soak(&cut, Opts { resume: true, campaign: Some(&c), ..Opts::default() }).unwrap();
    assert_same_campaign(&whole, &rw, &cut, &rc);
    let after = journal_lines(&cut);
    assert_eq!(after[..4], lines[..4], "the lines before the torn one kept as they were");
    assert!(!after.iter().any(|l| l.as_str() == torn), "the torn line is gone");
    assert!(after.iter().all(|l| serde_json::from_str::<Line>(l).is_ok()), "every line whole");
    assert_eq!(after.len(), 1 + 5 + 1);
}

#[test]
fn a_torn_last_line_is_dropped_and_corruption_before_it_is_an_error_naming_the_line() {
    let tmp = tempfile::tempdir().unwrap();
    let c = campaign_file(tmp.path(), &CAMPAIGN.replace("episodes = 5", "episodes = 3"));
    let dir = tmp.path().join("run");
    soak(&dir, Opts { campaign: Some(&c), stop_after: Some(2), ..Opts::default() }).unwrap();
    let lines = journal_lines(&dir);
    assert_eq!(lines.len(), 3, "header and two episodes");
    let path = journal::path_in(&dir);
    let whole = lines.join("\n") + "\n";

    // A partial last line (no newline): dropped, the lines before it kept.
    let partial = r#"{"kind":"episode","epis"#;
    std::fs::write(&path, format!("{whole}{partial}")).unwrap();
    let j = journal::read(&path).unwrap();
    let t = j.torn.as_ref().expect("a torn line");
    assert_eq!((t.line, t.bytes), (4, partial.len()));
    assert!(t.reason.contains("no newline"), "{}", t.reason);
    assert_eq!((j.scored.len(), j.valid_len), (2, whole.len() as u64));

    // A last line that ends in its newline yet does not parse: dropped too.
    std::fs::write(&path, format!("{whole}{}\n", &lines[2][..40])).unwrap();
    let j = journal::read(&path).unwrap();
    assert_eq!(j.torn.as_ref().map(|t| t.line), Some(4));
    assert_eq!(j.scored.len(), 2);

    // The same line before the last: an error naming line 3.
    let bad = format!("{}\n{}\n{}\n{}\n", lines[0], lines[1], &lines[2][..40], lines[2]);
    std::fs::write(&path, &bad).unwrap();
    let e = journal::read(&path).unwrap_err().to_string();
    assert!(e.contains("line 3"), "{e}");
    let e = soak(&dir, Opts { resume: true, ..Opts::default() }).unwrap_err();
    assert!(format!("{e:#}").contains("line 3"), "{e:#}");
    assert_eq!(std::fs::read_to_string(&path).unwrap(), bad, "a refused resume leaves the journal be");

    // An episode journaled twice, and a journal without its header: errors naming the line.
    std::fs::write(&path, format!("{whole}{}\n", lines[1])).unwrap();
    let e = journal::read(&path).unwrap_err().to_string();
    assert!(e.contains("line 4") && e.contains("episode 0 again"), "{e}");
    std::fs::write(&path, format!("{}\n{}\n", lines[1], lines[2])).unwrap();
    let e = journal::read(&path).unwrap_err().to_string();
    assert!(e.contains("line 1") && e.contains("header"), "{e}");
    std::fs::write(&path, &lines[0][..30]).unwrap();
    let e = journal::read(&path).unwrap_err().to_string();
    assert!(e.contains("no complete header"), "{e}");

    // Back to the torn journal: the resume cuts the torn line away and finishes the campaign.
    std::fs::write(&path, format!("{whole}{partial}")).unwrap();
    let r = soak(&dir, Opts { resume: true, ..Opts::default() }).unwrap();
    assert_eq!(r.episodes, 3);
    let j = journal::read(&path).unwrap();
    assert!(j.torn.is_none() && j.ended);
    assert_eq!(j.scored.iter().map(|s| s.episode).collect::<Vec<_>>(), [0, 1, 2]);
    assert!(std::fs::read_to_string(&path).unwrap().starts_with(&whole));
}

#[test]
fn a_resume_that_contradicts_the_journal_is_refused_naming_what_differs() {
    let tmp = tempfile::tempdir().unwrap();
    let c = campaign_file(tmp.path(), &CAMPAIGN.replace("episodes = 5", "episodes = 3"));
    let dir = tmp.path().join("run");
    soak(&dir, Opts { campaign: Some(&c), stop_after: Some(1), ..Opts::default() }).unwrap();
    let path = journal::path_in(&dir);
    let before = std::fs::read_to_string(&path).unwrap();
    let resume = |o: Opts<'_>| {
        let e = soak(&dir, Opts { resume: true, ..o }).unwrap_err();
        format!("{e:#}")
    };

    let e = resume(Opts { seed: Some(12), ..Opts::default() });
    assert!(e.contains("seed (--seed): the journal's 11, this run's 12"), "{e}");
    let e = resume(Opts { episodes: Some(4), ..Opts::default() });
    assert!(e.contains("episodes (--episodes): the journal's 3, this run's 4"), "{e}");
    let other = tmp.path().join("other");
    std::fs::create_dir_all(&other).unwrap();
    let c2 = campaign_file(
        &other,
        &CAMPAIGN.replace("episodes = 5", "episodes = 3").replace("run_on_s = 0.03", "run_on_s = 0.05"),
    );
    let e = resume(Opts { campaign: Some(&c2), ..Opts::default() });
    assert!(e.contains("campaign (--campaign): its timing differ"), "{e}");
    let e = resume(Opts { set: vec!["contact.mu_dynamic=0.25".into()], ..Opts::default() });
    assert!(
        e.contains("rig configuration (--config, --set)") && e.contains("--set contact.mu_dynamic=0.25"),
        "{e}"
    );
    assert!(e.contains("another campaign"), "{e}");
    // The same campaign from its file, as given the first time, is no contradiction; but
    // starting it afresh over the unfinished journal is refused.
    let e = format!("{:#}", soak(&dir, Opts { campaign: Some(&c), ..Opts::default() }).unwrap_err());
    assert!(e.contains("unfinished campaign (1 of 3 episodes scored)") && e.contains("--resume"), "{e}");
    assert_eq!(std::fs::read_to_string(&path).unwrap(), before, "nothing refused touched the journal");
    let r = soak(&dir, Opts { resume: true, campaign: Some(&c), seed: Some(11), ..Opts::default() }).unwrap();
    assert_eq!(r.episodes, 3);
    // Nothing to resume where there is no journal.
    let e = format!("{:#}", soak(&other, Opts { resume: true, ..Opts::default() }).unwrap_err());
    assert!(e.contains("nothing to resume"), "{e}");
}
