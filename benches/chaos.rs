//! A chaos campaign as a benchmark (`tests/chaos/mod.rs` holds it; its short version runs in the
//! suite, `tests/chaos_campaign.rs`): a soak campaign on a fleet of rigs behind a zenoh router
//! while, on a seeded schedule, a rig is SIGKILLed and started again, the router is killed and
//! started again, and the campaign's own process is killed and resumed (`soak --resume`); at the
//! end its scores against a calm campaign's of the same seed on one rig.
//!
//! `cargo bench --bench chaos -- --minutes M` (0.5 when absent), with `--episodes E` (default:
//! enough to outlast the chaos, about four a second), `--rigs N` (2), `--seed S` (7, the
//! campaign's and the schedule's) and `--every-s T` (8: the mean wall time between two
//! disruptions). Prints the disruptions survived and "scores identical: true|false"; exits 1 when
//! they differ. Reports, never asserts timing.

#[path = "../tests/chaos/mod.rs"]
mod chaos;
mod common;

fn main() {
    let minutes: f64 = common::arg("--minutes", 0.5);
    let o = chaos::Options {
        minutes,
        episodes: common::arg("--episodes", (minutes * 60.0 * 4.0).ceil().max(20.0) as u32),
        rigs: common::arg("--rigs", 2),
        seed: common::arg("--seed", 7),
        every_s: common::arg("--every-s", 8.0),
        verbose: true,
        at_episodes: None,
    };
    let r = chaos::run(&o);
    println!(
        "survived: {} rig kills, {} router restarts, {} campaign kills; the campaign resumed {} more times \
         after losing every rig; {:.1} s of chaos campaign (the calm one: {:.1} s)",
        r.rig_kills, r.router_restarts, r.campaign_kills, r.campaign_restarts, r.wall_s, r.calm_wall_s
    );
    println!("episodes scored: {} of {}; scores identical: {}", r.episodes_scored, o.episodes, r.identical);
    for d in &r.differences {
        println!("  differs: {d}");
    }
    if !r.identical {
        std::process::exit(1);
    }
}
