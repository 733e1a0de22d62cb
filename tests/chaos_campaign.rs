//! The chaos campaign's short version (`cargo bench --bench chaos` is the long one): a campaign on
//! two rigs behind a router loses a rig (SIGKILLed and started again), the router (killed and
//! started again) and its own process (killed and resumed from its journal), each at a count of
//! scored episodes, and still ends with every episode scored once and the scores of a calm
//! campaign of the same seed on one rig. Loopback only, multicast scouting off, every wait bounded.

mod chaos;

#[test]
fn a_campaign_that_loses_a_rig_its_router_and_its_own_process_scores_as_a_calm_one() {
    let o = chaos::Options {
        minutes: 0.0,
        episodes: 60,
        rigs: 2,
        seed: 11,
        every_s: 0.0,
        verbose: true,
        at_episodes: Some(vec![12, 24, 36]),
    };
    let r = chaos::run(&o);
    eprintln!("{r:?}; the calm campaign took {:.1} s", r.calm_wall_s);
    assert_eq!((r.rig_kills, r.router_restarts, r.campaign_kills), (1, 1, 1), "one disruption of each kind");
    assert_eq!(r.episodes_scored, 60, "every episode scored");
    assert!(r.identical, "the scores differ from the calm campaign's: {:?}", r.differences);
}
