//! `bsmc reproduce`'s order-`n` section: the `motor-link` (n = 3) and
//! `flexible-joint` (n = 4) scenarios with every preset in both derivative
//! modes, the controller's step cost per mode, figures and verdicts.

use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use bsmc_core::{Preset, StrictSmc};
use bsmc_sim::{Metrics, Recording, Scenario};

use crate::plot::{self, Figure, Line, Panel, COLORS};
use crate::report::{Captioned, Verdict};
use crate::reproduce::Entry;

type BoxError = Box<dyn std::error::Error + Send + Sync>;

/// The two plants: scenario stem, label.
pub(crate) const PLANTS: [(&str, &str); 2] = [
    ("motor-link", "motor-link (n = 3, 5 kHz)"),
    ("flexible-joint", "flexible-joint (n = 4, 2 kHz)"),
];

/// The derivative modes, as the `order_n.derivatives` key spells them.
pub(crate) const MODES: [&str; 2] = ["exact", "command-filtered"];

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

fn find<'a>(
    entries: &[&'a Entry],
    scenario: &str,
    mode: &str,
    preset: &str,
) -> Option<&'a Metrics> {
    entries
        .iter()
        .find(|e| {
            e.study == "order-n"
                && e.variant == mode
                && e.metrics.scenario == scenario
                && e.metrics.preset == preset
        })
        .map(|e| &e.metrics)
}

/// An optional error in mrad ([`crate::report::mrad`]; `-` when absent).
fn mrad(x: Option<f64>) -> String {
    crate::report::mrad(x.unwrap_or(f64::NAN))
}

/// The controller's own cost per step: a fresh controller fed the recorded
/// measurement of `rec` (and the scenario's reference) `repeats` times; the
/// median ns per step.
pub(crate) fn step_cost_ns(s: &Scenario, preset: Preset, rec: &Recording) -> Result<f64, BoxError> {
    fn time<const N: usize>(s: &Scenario, preset: Preset, rec: &Recording) -> Result<f64, BoxError>
    where
        bsmc_core::Order<N>: bsmc_core::SupportedOrder,
    {
        let cfg = s.strict_config::<N>(preset)?;
        let inputs: Vec<_> = rec
            .t
            .iter()
            .zip(&rec.y)
            .map(|(t, y)| (*y, s.reference_n::<N>(*t)))
            .collect();
        let mut times = Vec::new();
        for _ in 0..5 {
            let mut ctl = StrictSmc::new(cfg)?;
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
    match s.order() {
        3 => time::<3>(s, preset, rec),
        4 => time::<4>(s, preset, rec),
        n => Err(format!("step cost: order {n} is not an order-n plant").into()),
    }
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
            // a run that diverged is never ranked (its partial RMS does not count)
            let rms = |p: &str| find(entries, &s, mode, p).and_then(|m| m.ranked_rms_error_rad());
            let bsc = rms("bsc").unwrap_or(f64::NAN);
            let mut ok = 0;
            let mut ev = Vec::new();
            for p in ["bsdc", "bsdfc"] {
                let x = rms(p).unwrap_or(f64::NAN);
                if x < bsc {
                    ok += 1;
                }
                ev.push(format!(
                    "{} {} vs BSC {} mrad ({:.2}x)",
                    p.to_uppercase(),
                    mrad(Some(x)),
                    mrad(Some(bsc)),
                    bsc / x
                ));
            }
            v.push(Verdict {
                source: format!("paper's claim at order n, {label}"),
                claim: format!(
                    "At q0 = pi/2 the deadzone-compensating presets track better than BSC: BSDC and BSDFC have a smaller RMS error than BSC ({s}, {mode} derivatives)."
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
                title: format!("{mode} derivatives"),
                ylabel: "e (mrad)".into(),
                lines: runs
                    .iter()
                    .filter(|(m, md, _)| m.scenario == name && md == mode)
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
                .find(|(m, md, _)| m.scenario == name && *md == mode && m.preset == preset)
                .map_or("-".into(), |(m, _, _)| mrad(m.rms_error_rad))
        };
        out.push(Captioned {
            path,
            caption: format!(
                "{label} at q0 = pi/2: the tracking error e = y - y_d of BSC and BSDFC over the metrics window, \
                 exact derivatives (top: RMS {} and {} mrad) and command-filtered (bottom: RMS {} and {} mrad), \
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
         scenarios (computed from the rows below), and the spectral radius of each mode's sampled loop (`bsmc analyze`, \
         the same at both operating points).\n\n| plant | preset | command-filtered / exact, q0 = 0 | command-filtered / exact, pi/2 | radius exact | radius command-filtered |\n|---|---|---|---|---|---|\n",
    );
    for (plant, _) in PLANTS {
        let [s0, s1, _, _] = scenarios(plant);
        for p in Preset::ALL {
            let ratio = |s: &str| {
                let e = find(entries, s, "exact", p.name()).and_then(|m| m.rms_error_rad);
                let f =
                    find(entries, s, "command-filtered", p.name()).and_then(|m| m.rms_error_rad);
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
        `PLANT-vertical-disturbed`, 20 s each, errors in mrad over [2 s, 20 s], ideal sensor. \
        The flexible joint's disturbed scenario at q0 = 0 adds 5 % link mass, the others 50 % (see the scenario files).\n"
    );
    let _ = writeln!(r, "{}", ratio_table(entries));
    for (plant, label) in PLANTS {
        let [s0, s1, d0, d1] = scenarios(plant);
        let _ = writeln!(
            r,
            "### {label}\n\n| preset | derivatives | RMS q0 = 0 | max q0 = 0 | RMS pi/2 | max pi/2 | chatter pi/2 (V) | saturated pi/2 | RMS disturbed 0 | peaks disturbed 0 | RMS disturbed pi/2 | peaks disturbed pi/2 |\n|---|---|---|---|---|---|---|---|---|---|---|---|"
        );
        for mode in MODES {
            for p in Preset::ALL {
                let get = |s: &str| find(entries, s, mode, p.name());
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
                    "| {} | {mode} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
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
