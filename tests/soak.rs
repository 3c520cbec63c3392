//! Soak: 10^6 control steps (2000 s simulated)
//! of `scenarios/soak.toml` (horizontal link, simulation gains, the reference
//! changing amplitude and frequency every 100 s, voltage pulses every 300 s,
//! a payload on the link in [500, 900) and [1400, 1800) s: all periodic with
//! 900 s), streamed, nothing
//! recorded. Every step: estimates inside their projection sets, no fault
//! flag (the voltage may saturate for a few samples right after the
//! reference jumps at a segment switch, nowhere else). Over the run: the FWNN weight norm and the tracking error do not
//! grow. The same command from the shell:
//! `bsmc run --scenario scenarios/soak.toml --preset bsdfc`.

use bsmc_core::Preset;
use bsmc_sim::{run_with, RunOptions, Scenario};

#[test]
fn one_million_steps_stay_bounded_and_do_not_degrade() {
    let s = Scenario::from_toml(include_str!("../scenarios/soak.toml"), "soak.toml").unwrap();
    let mut steps = 0u64;
    let mut flags = 0u64;
    let mut saturated = 0u64;
    // per 100 s segment: sum of squared true error, count, max theta norm
    let mut seg = vec![(0.0f64, 0u64, 0.0f64); 20];
    let m = run_with(&s, Preset::Bsdfc, RunOptions::default(), |x| {
        steps += 1;
        if x.fault != 0.0 {
            flags += 1;
        }
        // the reference jumps where a schedule segment starts (every 100 s):
        // a one-sample saturation there is the controller's answer to a step
        if x.saturated != 0.0 {
            let since_switch = x.t - (x.t / 100.0).floor() * 100.0;
            assert!(
                since_switch < 0.1,
                "saturated away from a reference jump at t = {}",
                x.t
            );
            saturated += 1;
        }
        assert!(x.voltage.is_finite() && x.voltage.abs() <= 24.0);
        assert!(x.theta2_norm <= 100.0 + 1e-9);
        assert!(
            (0.5..=1.5).contains(&x.mr) && (0.5..=1.5).contains(&x.ml),
            "t={}",
            x.t
        );
        assert!(
            (0.0..=1.0).contains(&x.dmr) && (-1.0..=0.0).contains(&x.dml),
            "t={}",
            x.t
        );
        assert!((0.05..=1.0).contains(&x.alpha));
        assert!((1150.0..=4600.0).contains(&x.sigma0), "sigma0 {}", x.sigma0);
        // the steady part of each segment: 10 s after the reference switch
        // (the transient right after a switch depends on the phase there)
        let k = ((x.t / 100.0) as usize).min(19);
        if x.t - 100.0 * k as f64 >= 10.0 {
            let e = x.q - x.y_d;
            seg[k].0 += e * e;
            seg[k].1 += 1;
        }
        seg[k].2 = seg[k].2.max(x.theta2_norm);
    })
    .unwrap();
    assert_eq!(steps, 1_000_000);
    assert_eq!(flags, 0, "no fault flag");
    assert!(saturated <= 19 * 5, "{saturated} saturated samples");
    assert!(!m.diverged && m.fault_steps == 0 && m.resync_steps == 0);
    let rms: Vec<f64> = seg.iter().map(|(s, n, _)| (s / *n as f64).sqrt()).collect();
    let early = seg[1..6].iter().map(|s| s.2).fold(0.0, f64::max);
    let late = seg[15..20].iter().map(|s| s.2).fold(0.0, f64::max);
    eprintln!("soak: {steps} steps, {saturated} saturated samples, rms per segment {:?}, theta norm early {early:.2} late {late:.2}", rms.iter().map(|r| format!("{r:.2e}")).collect::<Vec<_>>());
    // Conditions repeat with period 900 s (9 segments): compare every
    // segment of the later passes with the same one in the first pass
    // (segment 0 holds the start-up, so the comparison starts at 10 vs 1).
    // Over a whole pass the second is no worse than the first (measured
    // 1.03x). Single segments vary more (up to 2x, segment 11 vs 2): on the
    // horizontal link the deadzone and friction estimates are not excited,
    // and the payload changes move them inside their bounds (mr_hat 1.0 ->
    // ~0.55, sigma4_hat to its upper bound), so a later pass starts each
    // segment from other estimates; what is not allowed is a trend.
    let pass = |ks: std::ops::Range<usize>| {
        let (s, n) = ks.fold((0.0, 0u64), |(s, n), k| (s + seg[k].0, n + seg[k].1));
        (s / n as f64).sqrt()
    };
    let (first_pass, second_pass) = (pass(1..10), pass(10..19));
    eprintln!("soak: rms over pass 1 {first_pass:.3e}, pass 2 {second_pass:.3e}");
    assert!(
        second_pass < 1.2 * first_pass,
        "pass 2 rms {second_pass:e} vs pass 1 {first_pass:e}"
    );
    for k in 10..20 {
        let first = k - 9;
        assert!(
            rms[k] < 2.5 * rms[first] + 1e-5,
            "segment {k}: rms {:e} vs {:e} in segment {first}",
            rms[k],
            rms[first]
        );
    }
    assert!(
        late <= 1.1 * early,
        "FWNN weight norm grows: {early} -> {late}"
    );
}
