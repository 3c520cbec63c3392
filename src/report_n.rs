//! `bsmc reproduce`'s order-`n` section: the `motor-link` (n = 3) and
//! `flexible-joint` (n = 4) scenarios with every preset in both derivative
//! modes, the controller's step cost per mode, figures and verdicts.

use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use bsmc_core::Preset;
use bsmc_sim::{AtOrder, Metrics, OrderParts, Recording, Scenario};

use crate::plot::{self, Figure, Line, Panel, COLORS};
use crate::report::{Captioned, Verdict};
use crate::results::Entry;

type BoxError = Box<dyn std::error::Error + Send + Sync>;

/// The two plants: scenario stem, label.
pub(crate) const PLANTS: [(&str, &str); 2] = [
    ("motor-link", "motor-link (n = 3, 5 kHz)"),
    ("flexible-joint", "flexible-joint (n = 4, 2 kHz)"),
];

/// The derivative modes, as the `order_n.derivatives` key spells them.
pub(crate) const MODES: [&str; 2] = ["exact", "command-filtered"];

/// 20 bits per turn, the shipped encoder (rad).
pub(crate) const BITS20: &str = "5.992112452678286e-6";
/// 16 bits per turn (rad).
pub(crate) const BITS16: &str = "9.587379924285257e-5";

/// The sensors of the study: label, `sensor.resolution_rad`.
pub(crate) const SENSORS: [(&str, &str); 3] =
    [("ideal", "0"), ("20-bit", BITS20), ("16-bit", BITS16)];

/// The shipped law (MODEL.md section 10) and section 9's literal one with
/// the settings it shipped with before issue 29.
pub(crate) const FORMS: [&str; 2] = ["robust", "literal"];

/// The `--set` overrides of section 9's literal law as it shipped before
/// the robust form: observer poles -1000 rad/s (motor-link) / -400 rad/s and
/// `c_i = 25` (flexible joint), section 8's damping rule at every step,
/// `phi = 4 K2 T`.
pub(crate) fn literal_settings(plant: &str) -> Vec<String> {
    let motor = plant.starts_with("motor-link");
    let mut v = vec![
        "order_n.form=literal".to_string(),
        "order_n.damping_beyond_step2=1".into(),
        "controller.boundary_layer=rule".into(),
        format!(
            "order_n.observer_pole_rad_s={}",
            if motor { 1000 } else { 400 }
        ),
    ];
    if !motor {
        v.push("order_n.c=[25, 25, 25, 25]".into());
    }
    v
}

/// The variant label of a run: `"MODE, FORM, SENSOR"`.
pub(crate) fn variant(mode: &str, form: &str, sensor: &str) -> String {
    format!("{mode}, {form}, {sensor}")
}

/// The variant of the Kalman-gain runs with `sensor` (exact mode, robust form).
pub(crate) fn kalman_variant(sensor: &str) -> String {
    format!("{}, kalman", variant("exact", "robust", sensor))
}

/// The shipped configuration's variant in `mode` (robust form, 20-bit encoder).
pub(crate) fn shipped(mode: &str) -> String {
    variant(mode, "robust", "20-bit")
}

/// One order-n run of the report: variant, scenario, overrides, preset, record.
pub(crate) type OrderNJob = (String, String, Vec<String>, Preset, bool);

/// Every order-n run: eight scenarios, five presets, two modes; the robust
/// form with the three sensors, the literal form with the ideal and the
/// 20-bit one.
pub(crate) fn jobs() -> Vec<OrderNJob> {
    let mut v = Vec::new();
    for (plant, _) in PLANTS {
        for s in scenarios(plant) {
            for mode in MODES {
                for form in FORMS {
                    for (sensor, q) in SENSORS {
                        if form == "literal" && sensor == "16-bit" {
                            continue;
                        }
                        let mut o = vec![
                            format!("order_n.derivatives={mode}"),
                            format!("sensor.resolution_rad={q}"),
                        ];
                        if form == "literal" {
                            o.extend(literal_settings(plant));
                        }
                        for p in Preset::ALL {
                            let var = variant(mode, form, sensor);
                            let rec = var == shipped(mode) && records(&s, p);
                            v.push((var, s.clone(), o.clone(), p, rec));
                        }
                    }
                }
            }
        }
    }
    // the observer's steady-state Kalman gains against the placed poles
    // (MODEL.md section 10): exact mode, the compensating presets, 20 and 16 bits
    for (plant, _) in PLANTS {
        for s in scenarios(plant) {
            for (sensor, q) in &SENSORS[1..] {
                for p in [Preset::Bdfc, Preset::Bsdfc] {
                    v.push((
                        kalman_variant(sensor),
                        s.clone(),
                        vec![
                            "order_n.derivatives=exact".into(),
                            format!("sensor.resolution_rad={q}"),
                            "order_n.observer=kalman".into(),
                        ],
                        p,
                        false,
                    ));
                }
            }
        }
    }
    v
}

/// The scenarios of one plant: `q0 = 0`, `pi/2`, each undisturbed and disturbed.
pub(crate) fn scenarios(plant: &str) -> [String; 4] {
    [
        plant.to_string(),
        format!("{plant}-vertical"),
        format!("{plant}-disturbed"),
        format!("{plant}-vertical-disturbed"),
    ]
}

/// Which order-`n` runs keep their recording (for the figures): BSC and
/// BSDFC at `q0 = pi/2`, both modes.
pub(crate) fn records(scenario: &str, preset: Preset) -> bool {
    scenario.ends_with("-vertical") && matches!(preset, Preset::Bsc | Preset::Bsdfc)
}

/// The metrics of `preset` on `scenario` in `variant` ([`variant`]).
fn find<'a>(
    entries: &[&'a Entry],
    scenario: &str,
    variant: &str,
    preset: &str,
) -> Option<&'a Metrics> {
    entries
        .iter()
        .find(|e| {
            e.study == "order-n"
                && e.variant == variant
                && e.metrics.scenario == scenario
                && e.metrics.preset == preset
        })
        .map(|e| &e.metrics)
}

/// The RMS error of a run that may be ranked: neither diverged nor lost
/// tracking (MODEL.md section 10).
fn ranked(m: &Metrics) -> Option<f64> {
    m.ranked_rms_error_rad()
}

/// An optional error in mrad ([`crate::report::mrad`]; `-` when absent).
fn mrad(x: Option<f64>) -> String {
    crate::report::mrad(x.unwrap_or(f64::NAN))
}

/// The controller's own cost per step: a fresh controller fed the recorded
/// measurement of `rec` (and the scenario's reference) `repeats` times; the
/// median ns per step.
pub(crate) fn step_cost_ns(s: &Scenario, preset: Preset, rec: &Recording) -> Result<f64, BoxError> {
    struct Time<'r>(Preset, &'r Recording);
    impl AtOrder for Time<'_> {
        type Output = Result<f64, BoxError>;
        fn at<const N: usize, P>(self, parts: OrderParts<'_, N, P>) -> Self::Output
        where
            bsmc_core::Order<N>: bsmc_core::SupportedOrder,
        {
            let (preset, rec) = (self.0, self.1);
            let fresh = parts.controller(preset)?;
            let inputs: Vec<_> = rec
                .t
                .iter()
                .zip(&rec.y)
                .map(|(t, y)| (*y, parts.reference(*t)))
                .collect();
            let mut times = Vec::new();
            for _ in 0..5 {
                let mut ctl = fresh.clone();
                let start = Instant::now();
                let mut acc = 0.0;
                for (y, r) in &inputs {
                    acc += std::hint::black_box(ctl.step(*y, *r)).voltage;
                }
                std::hint::black_box(acc);
                times.push(start.elapsed().as_secs_f64() * 1e9 / inputs.len().max(1) as f64);
            }
            times.sort_by(f64::total_cmp);
            Ok(times[times.len() / 2])
        }
    }
    s.at_order(Time(preset, rec))
}

/// One step cost: plant, mode, median ns per step.
pub(crate) struct StepCost {
    pub plant: &'static str,
    pub mode: &'static str,
    pub ns: f64,
}

/// The claims about the order-`n` plants, judged on the runs.
pub(crate) fn verdicts(entries: &[&Entry]) -> Vec<Verdict> {
    let mut v = Vec::new();
    for (plant, label) in PLANTS {
        let s = format!("{plant}-vertical");
        for mode in MODES {
            // a run that diverged or lost tracking is never ranked (MODEL.md
            // section 10): it counts as worse than any run that tracks
            let shipped = shipped(mode);
            let get = |p: &str| find(entries, &s, &shipped, p);
            let rms = |p: &str| get(p).and_then(ranked);
            let bsc = rms("bsc");
            let mut ok = 0;
            let mut ev = Vec::new();
            for p in ["bsdc", "bsdfc"] {
                let x = rms(p);
                if match (x, bsc) {
                    (Some(x), Some(b)) => x < b,
                    (Some(_), None) => true,
                    _ => false,
                } {
                    ok += 1;
                }
                let tag = |m: Option<&Metrics>| {
                    if m.and_then(ranked).is_some() {
                        ""
                    } else {
                        " (lost tracking: not ranked)"
                    }
                };
                ev.push(format!(
                    "{} {} mrad{} vs BSC {} mrad{}",
                    p.to_uppercase(),
                    mrad(get(p).and_then(|m| m.rms_error_rad)),
                    tag(get(p)),
                    mrad(get("bsc").and_then(|m| m.rms_error_rad)),
                    tag(get("bsc")),
                ));
            }
            v.push(Verdict {
                source: format!("paper's claim at order n, {label}"),
                claim: format!(
                    "At q0 = pi/2 the deadzone-compensating presets track better than BSC: BSDC and BSDFC have a smaller RMS error than BSC, or track where BSC loses tracking ({s}, {mode} derivatives, the shipped 20-bit encoder)."
                ),
                verdict: if ok == 2 {
                    "REPRODUCED"
                } else if ok == 0 {
                    "NOT REPRODUCED"
                } else {
                    "PARTLY REPRODUCED"
                },
                evidence: ev.join("; "),
            });
        }
    }
    v
}

/// The figures: the tracking error of BSC and BSDFC at `q0 = pi/2` in both
/// modes, one panel per mode.
pub(crate) fn figures(
    dir: &Path,
    runs: &[(&Metrics, &str, &Recording)],
) -> Result<Vec<Captioned>, BoxError> {
    let mut out = Vec::new();
    for (plant, label) in PLANTS {
        let name = format!("{plant}-vertical");
        let s = crate::load_scenario(&name, &[])?;
        let w = (s.metrics_start_secs, s.duration_secs);
        let panels: Vec<Panel<'_>> = MODES
            .iter()
            .map(|mode| Panel {
                title: format!("{mode} derivatives, 20-bit encoder"),
                ylabel: "e (mrad)".into(),
                lines: runs
                    .iter()
                    .filter(|(m, md, _)| m.scenario == name && *md == shipped(mode))
                    .map(|(m, _, r)| Line {
                        label: format!(
                            "{} (RMS {} mrad)",
                            m.preset.to_uppercase(),
                            mrad(m.rms_error_rad)
                        ),
                        t: &r.t,
                        y: r.e.iter().map(|x| x * 1e3).collect(),
                        color: if m.preset == "bsc" {
                            COLORS[1]
                        } else {
                            COLORS[4]
                        },
                    })
                    .collect(),
                hlines: vec![],
            })
            .collect();
        let path = dir.join(format!("order-n-{plant}.svg"));
        plot::draw(
            &path,
            &Figure {
                title: format!("{name}: tracking error, exact vs command-filtered derivatives"),
                panels,
                window: w,
                marks: vec![],
                shared_y: false,
            },
        )?;
        let rms = |mode: &str, preset: &str| {
            runs.iter()
                .find(|(m, md, _)| m.scenario == name && *md == shipped(mode) && m.preset == preset)
                .map_or("-".into(), |(m, _, _)| mrad(m.rms_error_rad))
        };
        out.push(Captioned {
            path,
            caption: format!(
                "{label} at q0 = pi/2 with the shipped 20-bit encoder: the tracking error e = y - y_d of BSC and BSDFC \
                 over the metrics window, exact derivatives (top: RMS {} and {} mrad) and command-filtered (bottom: RMS {} and {} mrad), \
                 each panel on its own scale. The filtered law replaces the virtual controls' derivatives by \
                 second-order command filters with Farrell's compensated errors (docs/MODEL.md 9.8): their lag, and \
                 what it does to the observer, is where the two differ.",
                rms("exact", "bsc"),
                rms("exact", "bsdfc"),
                rms("command-filtered", "bsc"),
                rms("command-filtered", "bsdfc"),
            ),
        });
    }
    Ok(out)
}

/// The spectral radius of the sampled loop (`bsmc analyze`) of `preset` on
/// the `plant`'s `q0 = 0` scenario in `mode` (the same at every operating
/// point: the analysis linearises the nominal model without gravity).
fn radius(plant: &str, mode: &str, preset: Preset) -> Option<f64> {
    let s = crate::load_scenario(plant, &[format!("order_n.derivatives=\"{mode}\"")]).ok()?;
    bsmc_sim::analyze_scenario(&s, preset)
        .ok()
        .map(|a| a.spectral_radius)
}

/// What the command-filtered mode costs in tracking, per plant and preset:
/// its RMS error over the exact mode's on the undisturbed scenarios, with
/// the analysis radius of both modes.
fn ratio_table(entries: &[&Entry]) -> String {
    let mut r = String::from(
        "### Command-filtered against exact\n\nThe command-filtered RMS error over the exact one on the undisturbed \
         scenarios with the shipped 20-bit encoder (computed from the rows below), and the spectral radius of each mode's sampled loop (`bsmc analyze`, \
         the same at both operating points).\n\n| plant | preset | command-filtered / exact, q0 = 0 | command-filtered / exact, pi/2 | radius exact | radius command-filtered |\n|---|---|---|---|---|---|\n",
    );
    for (plant, _) in PLANTS {
        let [s0, s1, _, _] = scenarios(plant);
        for p in Preset::ALL {
            let ratio = |s: &str| {
                let e = find(entries, s, &shipped("exact"), p.name()).and_then(|m| m.rms_error_rad);
                let f = find(entries, s, &shipped("command-filtered"), p.name())
                    .and_then(|m| m.rms_error_rad);
                match (e, f) {
                    (Some(e), Some(f)) if e > 0.0 => format!("{:.2}", f / e),
                    _ => "-".into(),
                }
            };
            let rad = |m: &str| radius(plant, m, p).map_or("-".into(), |x| format!("{x:.4}"));
            let _ = writeln!(
                r,
                "| {plant} | {} | {} | {} | {} | {} |",
                p.name().to_uppercase(),
                ratio(&s0),
                ratio(&s1),
                rad("exact"),
                rad("command-filtered")
            );
        }
    }
    r
}

/// The scenario tags of the "lost in" lists: `q0 = 0`, `pi/2`, disturbed.
const TAGS: [&str; 4] = ["0", "pi/2", "0 dist.", "pi/2 dist."];

/// Where a variant loses tracking: the tags of the scenarios, `-` if none.
fn lost_in(entries: &[&Entry], plant: &str, variant: &str, preset: &str) -> String {
    let lost: Vec<&str> = scenarios(plant)
        .iter()
        .zip(TAGS)
        .filter(|(s, _)| {
            find(entries, s, variant, preset).is_some_and(|m| m.lost_tracking != Some(false))
        })
        .map(|(_, t)| t)
        .collect();
    if lost.is_empty() {
        "-".into()
    } else {
        lost.join(", ")
    }
}

/// `RMS / chatter` at `q0 = pi/2` and where the variant loses tracking.
fn glance_cell(entries: &[&Entry], plant: &str, variant: &str, preset: &str) -> String {
    let m = find(entries, &format!("{plant}-vertical"), variant, preset);
    let rms = mrad(m.and_then(|m| m.rms_error_rad));
    let ch = m
        .and_then(|m| m.voltage_chatter_volts)
        .map_or("-".into(), |x| format!("{x:.3}"));
    match lost_in(entries, plant, variant, preset).as_str() {
        "-" => format!("{rms} / {ch}"),
        l => format!("{rms} / {ch} **lost: {l}**"),
    }
}

/// The sensor table of one plant: every mode and preset, the robust form
/// with three sensors and the literal one with two.
pub(crate) fn sensor_table(entries: &[&Entry], plant: &str) -> String {
    let mut t = String::from(
        "| derivatives | preset | robust, ideal | robust, 20-bit (shipped) | robust, 16-bit | literal, ideal | literal, 20-bit |\n|---|---|---|---|---|---|---|\n",
    );
    for mode in MODES {
        for p in Preset::ALL {
            let cell = |form: &str, sensor: &str| {
                glance_cell(entries, plant, &variant(mode, form, sensor), p.name())
            };
            let _ = writeln!(
                t,
                "| {mode} | {} | {} | {} | {} | {} | {} |",
                p.name().to_uppercase(),
                cell("robust", "ideal"),
                cell("robust", "20-bit"),
                cell("robust", "16-bit"),
                cell("literal", "ideal"),
                cell("literal", "20-bit"),
            );
        }
    }
    t
}

/// Poles against Kalman gains per plant: the compensating presets in exact
/// mode with 20 and 16 bits, RMS / chatter at both undisturbed operating
/// points and where the run lost tracking.
pub(crate) fn observer_table(entries: &[&Entry]) -> String {
    let mut t = String::from(
        "| plant | preset | sensor | poles, q0 = 0 | poles, pi/2 | poles lost in | Kalman, q0 = 0 | Kalman, pi/2 | Kalman lost in |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for (plant, _) in PLANTS {
        let [s0, s1, _, _] = scenarios(plant);
        for p in [Preset::Bdfc, Preset::Bsdfc] {
            for (sensor, _) in &SENSORS[1..] {
                let cell = |s: &str, var: &str| {
                    let m = find(entries, s, var, p.name());
                    format!(
                        "{} / {}",
                        mrad(m.and_then(|m| m.rms_error_rad)),
                        m.and_then(|m| m.voltage_chatter_volts)
                            .map_or("-".into(), |x| format!("{x:.3}"))
                    )
                };
                let (pv, kv) = (variant("exact", "robust", sensor), kalman_variant(sensor));
                let _ = writeln!(
                    t,
                    "| {plant} | {} | {sensor} | {} | {} | {} | {} | {} | {} |",
                    p.name().to_uppercase(),
                    cell(&s0, &pv),
                    cell(&s1, &pv),
                    lost_in(entries, plant, &pv, p.name()),
                    cell(&s0, &kv),
                    cell(&s1, &kv),
                    lost_in(entries, plant, &kv, p.name()),
                );
            }
        }
    }
    t
}

/// The section, appended to REPORT.md.
pub(crate) fn markdown(
    entries: &[&Entry],
    costs: &[StepCost],
    figures: &[Captioned],
    out: &Path,
) -> String {
    let mut r = String::new();
    let _ = writeln!(
        r,
        "\n## Order n: motor-link and flexible-joint\n\n\
        The plants of MODEL.md section 9 (docs/MODEL.md 9.13 for their coordinates and defaults), every preset in both \
        derivative modes (`order_n.derivatives`): the scenarios `PLANT`, `PLANT-vertical` (q0 = pi/2), `PLANT-disturbed` and \
        `PLANT-vertical-disturbed`, 20 s each, errors in mrad over [2 s, 20 s]. \
        The flexible joint's disturbed scenario at q0 = 0 adds 5 % link mass, the others 50 % (see the scenario files). \
        Each runs with the shipped law (section 10's robust form) and three sensors: ideal, the shipped 20-bit encoder \
        (`sensor.resolution_rad` = 2 pi / 2^20) and a 16-bit one; and with section 9's literal law and the settings it \
        shipped with before (`{}` on the motor-link, `{}` on the flexible joint) with the ideal and the 20-bit sensor. \
        A run that lost tracking (MODEL.md section 10: RMS error above half the reference's, or over 1 % of the samples \
        saturated outside 0.5 s after a disturbance event) is never ranked.\n",
        literal_settings("motor-link").join(" "),
        literal_settings("flexible-joint").join(" "),
    );
    let _ = writeln!(
        r,
        "### Sensors and forms at a glance\n\nEach cell: RMS error (mrad) / voltage chatter (V, the std of the per-sample \
        change) at q0 = pi/2, and the scenarios where the run lost tracking (of `0`, `pi/2`, `0 dist.`, `pi/2 dist.`).\n"
    );
    for (plant, label) in PLANTS {
        let _ = writeln!(r, "#### {label}\n\n{}", sensor_table(entries, plant));
    }
    let _ = writeln!(
        r,
        "### Observer gains: placed poles against steady-state Kalman gains\n\nThe shipped observer (every pole at \
        `-order_n.observer_pole_rad_s` on the nominal model) against `order_n.observer = \"kalman\"`: the discrete \
        Riccati equation on the zero-order-hold nominal model with the sensor's variance `q^2/12` and a held input \
        disturbance of `order_n.kalman_input_noise_volts` (default 0.03 V) as the process noise (MODEL.md section 10). \
        Exact mode, robust form; each cell RMS error (mrad) / chatter (V).\n\n{}",
        observer_table(entries)
    );
    let _ = writeln!(r, "{}", ratio_table(entries));
    for (plant, label) in PLANTS {
        let [s0, s1, d0, d1] = scenarios(plant);
        let _ = writeln!(
            r,
            "### {label}, shipped 20-bit encoder\n\n| preset | derivatives | RMS q0 = 0 | max q0 = 0 | RMS pi/2 | max pi/2 | chatter pi/2 (V) | saturated pi/2 | RMS disturbed 0 | peaks disturbed 0 | RMS disturbed pi/2 | peaks disturbed pi/2 | lost tracking |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|"
        );
        for mode in MODES {
            let var = shipped(mode);
            for p in Preset::ALL {
                let get = |s: &str| find(entries, s, &var, p.name());
                let peaks = |m: Option<&Metrics>| {
                    m.map_or("-".into(), |m| {
                        m.disturbance_peaks
                            .iter()
                            .map(|x| mrad(Some(x.peak_error_rad)))
                            .collect::<Vec<_>>()
                            .join(" / ")
                    })
                };
                let (a, b, c, d) = (get(&s0), get(&s1), get(&d0), get(&d1));
                let _ = writeln!(
                    r,
                    "| {} | {mode} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                    p.name().to_uppercase(),
                    mrad(a.and_then(|m| m.rms_error_rad)),
                    mrad(a.and_then(|m| m.max_error_rad)),
                    mrad(b.and_then(|m| m.rms_error_rad)),
                    mrad(b.and_then(|m| m.max_error_rad)),
                    b.and_then(|m| m.voltage_chatter_volts)
                        .map_or("-".into(), |x| format!("{x:.4}")),
                    b.and_then(|m| m.saturation_fraction)
                        .map_or("-".into(), |x| format!("{:.1} %", x * 100.0)),
                    mrad(c.and_then(|m| m.rms_error_rad)),
                    peaks(c),
                    mrad(d.and_then(|m| m.rms_error_rad)),
                    peaks(d),
                    lost_in(entries, plant, &var, p.name()),
                );
            }
        }
        let _ = writeln!(
            r,
            "\nPeaks: max |e| within 1 s after each event (pulse at 5 s / payload at 10 s / pulse at 15 s).\n"
        );
    }
    let _ = writeln!(
        r,
        "### Step cost per derivative mode\n\nThe controller alone (BSDFC, f64), fed the recorded measurement of the q0 = pi/2 \
        run again five times; the median ns per step on the machine that ran this report (not a benchmark: \
        `cargo bench --bench order_n_step` is).\n\n| plant | derivatives | ns per step | command-filtered / exact |\n|---|---|---|---|"
    );
    for (plant, _) in PLANTS {
        let ns = |m: &str| {
            costs
                .iter()
                .find(|c| c.plant == plant && c.mode == m)
                .map_or(f64::NAN, |c| c.ns)
        };
        for mode in MODES {
            let _ = writeln!(
                r,
                "| {plant} | {mode} | {:.0} | {} |",
                ns(mode),
                if mode == "exact" {
                    "-".into()
                } else {
                    format!("{:.2}", ns(mode) / ns("exact"))
                }
            );
        }
    }
    let _ = writeln!(r);
    for f in figures {
        let rel = f.path.strip_prefix(out).unwrap_or(&f.path);
        let name = rel
            .file_stem()
            .map_or(String::new(), |s| s.to_string_lossy().into_owned());
        let _ = writeln!(r, "![{name}]({})\n\n*{}*\n", rel.display(), f.caption);
    }
    r
}
