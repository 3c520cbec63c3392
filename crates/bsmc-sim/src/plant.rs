//! The Scorbot link (MODEL.md section 1): `J q'' = K_u D(V + V_dist) - G(q) - F_f`
//! with elasto-plastic friction, integrated with fixed-step RK4 sub-steps
//! under a zero-order hold of the voltage.
//!
//! [`Plant::derivatives`] writes the right-hand side with the model's
//! reference functions (`bsmc_core::ElastoPlastic`). [`Plant::advance`]
//! evaluates the same right-hand side through a per-period kernel with the
//! constants folded in and the operations ordered for a short dependency
//! chain (the four RK4 stages of a sub-step are serial, so their latency,
//! not their instruction count, sets the simulator's speed). The kernel
//! agrees with [`Plant::derivatives`] to a few ulp of the largest term, and
//! whole periods with a plain RK4 on [`Plant::derivatives`] to 1e-12 rad
//! (unit tests); it is not bit-identical to that RK4. Its `exp` and `sin`
//! are inline polynomials (within 3 and 3.4 ulp of the C library's, tested)
//! and its multiply-adds are `f64::mul_add`: on an x86 CPU with FMA,
//! [`Plant::advance`] runs a copy compiled with FMA instructions (chosen at
//! run time); elsewhere the same code uses the target's `fma` (an instruction
//! on aarch64, the C library's `fma` on x86 without FMA). `mul_add` is
//! exactly rounded either way (given a correctly rounded C `fma`, as glibc's
//! is), so both copies give the same bits (unit test). The few C-library
//! calls left (`sin_cos` once per period for gravity, `cos` for angle steps
//! over 0.03 rad within a period, `ln` when the Stribeck curve changes) are
//! not correctly rounded and may differ in the last bit between C libraries.

use bsmc_core::{paper, AdhesionModel, Deadzone, ElastoPlastic, Stribeck};

/// Physical parameters of the link, paper values by default.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkParams {
    /// Link mass `m` (kg).
    pub mass_kg: f64,
    /// Link length `L` (m).
    pub length_m: f64,
    /// Gravity `g` (m/s^2).
    pub gravity_m_s2: f64,
    /// Gear ratio `n` (-).
    pub gear_ratio: f64,
    /// Torque constant `k_t` (Nm/A).
    pub torque_constant_nm_per_a: f64,
    /// Armature resistance `R_m` (Ohm).
    pub resistance_ohm: f64,
    /// Gravity torque `G(q) = m L g cos q` on or off.
    pub gravity_enabled: bool,
    /// Actuator deadzone on the voltage.
    pub deadzone: Deadzone<f64>,
    /// Friction model.
    pub friction: ElastoPlastic<f64>,
    /// Encoder resolution (rad); 0 for an ideal encoder.
    pub encoder_resolution_rad: f64,
}

impl Default for LinkParams {
    fn default() -> Self {
        Self {
            mass_kg: paper::MASS_KG,
            length_m: paper::LENGTH_M,
            gravity_m_s2: paper::GRAVITY_M_S2,
            gear_ratio: paper::GEAR_RATIO,
            torque_constant_nm_per_a: paper::TORQUE_CONSTANT_NM_PER_A,
            resistance_ohm: paper::RESISTANCE_OHM,
            gravity_enabled: true,
            deadzone: Deadzone::paper(),
            friction: ElastoPlastic::paper(),
            encoder_resolution_rad: 0.0,
        }
    }
}

impl LinkParams {
    /// `J = m L^2 / 3` (kg m^2) for a given mass.
    pub fn inertia_kg_m2(&self, mass_kg: f64) -> f64 {
        mass_kg * self.length_m * self.length_m / 3.0
    }

    /// `K_u = n k_t / R_m` (Nm/V).
    pub fn torque_gain(&self) -> f64 {
        self.gear_ratio * self.torque_constant_nm_per_a / self.resistance_ohm
    }

    /// A LuGre variant of these parameters (`alpha = 1`).
    pub fn lugre(mut self) -> Self {
        self.friction.adhesion = AdhesionModel::LuGre;
        self
    }

    /// The nominal Stribeck curve.
    pub fn stribeck(&self) -> Stribeck<f64> {
        self.friction.stribeck
    }
}

/// The plant state.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct PlantState {
    /// Link angle `q` (rad).
    pub q: f64,
    /// Link velocity `v` (rad/s).
    pub v: f64,
    /// Bristle deflection `z` (rad).
    pub z: f64,
}

/// Largest number of pieces a sub-step is split into (keeps a step bounded).
pub const MAX_SPLIT: u32 = 4096;

/// The simulated link.
#[derive(Clone, Debug)]
pub struct Plant {
    /// Parameters (the mass is the initial one; see [`Plant::mass_kg`]).
    pub params: LinkParams,
    state: PlantState,
    mass_kg: f64,
    time_secs: f64,
    substep_secs: f64,
    splits: u64,
    /// `(F_c, F_s, y_cut)` of the last period: the Stribeck cut-off (a `ln`)
    /// is recomputed only when the curve changes.
    cut_cache: (f64, f64, f64),
}

impl Plant {
    /// A plant at rest at `q0` with sub-step `substep_secs` (default 1e-4 s).
    pub fn new(params: LinkParams, q0_rad: f64, substep_secs: f64) -> Self {
        Self {
            mass_kg: params.mass_kg,
            params,
            state: PlantState {
                q: q0_rad,
                v: 0.0,
                z: 0.0,
            },
            time_secs: 0.0,
            substep_secs,
            splits: 0,
            cut_cache: (f64::NAN, f64::NAN, 0.0),
        }
    }

    /// The current state.
    pub fn state(&self) -> PlantState {
        self.state
    }

    /// Sets the state.
    pub fn set_state(&mut self, s: PlantState) {
        self.state = s;
    }

    /// Simulated time (s).
    pub fn time_secs(&self) -> f64 {
        self.time_secs
    }

    /// The current link mass (kg).
    pub fn mass_kg(&self) -> f64 {
        self.mass_kg
    }

    /// Changes the link mass (a payload change): `J` and `G` follow.
    pub fn set_mass_kg(&mut self, m: f64) {
        self.mass_kg = m;
    }

    /// How many times a sub-step was split because the bristle dynamics were stiff.
    pub fn splits(&self) -> u64 {
        self.splits
    }

    /// The encoder reading of the current angle (quantised if configured).
    pub fn measure(&self) -> f64 {
        let r = self.params.encoder_resolution_rad;
        if r > 0.0 {
            (self.state.q / r).round() * r
        } else {
            self.state.q
        }
    }

    /// Friction torque `F_f` at the current state (Nm).
    pub fn friction_torque(&self) -> f64 {
        self.params.friction.force(self.state.z, self.state.v)
    }

    /// Gravity torque `G(q)` (Nm).
    pub fn gravity_torque(&self, q: f64) -> f64 {
        if self.params.gravity_enabled {
            self.mass_kg * self.params.length_m * self.params.gravity_m_s2 * q.cos()
        } else {
            0.0
        }
    }

    /// `(q', v', z')` for a deadzone output `u` (V, already through `D`),
    /// written with the model's reference functions (what
    /// [`Plant::advance`] integrates, to a few ulp).
    #[inline]
    pub fn derivatives(&self, s: &PlantState, u: f64) -> PlantState {
        let (zd, ff) = self.params.friction.z_dot_and_force(s.z, s.v);
        let j = self.params.inertia_kg_m2(self.mass_kg);
        let torque = self.params.torque_gain() * u - self.gravity_torque(s.q) - ff;
        PlantState {
            q: s.v,
            v: torque / j,
            z: zd,
        }
    }

    /// Holds the drive voltage `voltage` (V, incl. any disturbance) for
    /// `period_secs`: fixed RK4 sub-steps of `substep_secs`; a sub-step whose
    /// bristle rate `sigma0 |v| / g(v)` times its length exceeds 1.5 is split
    /// deterministically into `ceil(rate dt / 1.5)` pieces (at most
    /// [`MAX_SPLIT`]), and counted in [`Plant::splits`].
    ///
    /// The sub-steps evaluate [`Plant::derivatives`] through a kernel with
    /// the period's constants folded in (see the module docs); it agrees with
    /// [`Plant::derivatives`] to a few ulp (tested), not bit for bit.
    pub fn advance(&mut self, voltage: f64, period_secs: f64) {
        #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
        if std::is_x86_feature_detected!("fma") {
            // SAFETY: `advance_fma` only requires the FMA instructions, and
            // the CPU has them (checked just above).
            #[allow(unsafe_code)]
            unsafe {
                self.advance_fma(voltage, period_secs)
            };
            return;
        }
        self.advance_portable(voltage, period_secs);
    }

    /// [`Self::advance`] compiled with FMA instructions: the kernel's
    /// `mul_add`s become single instructions instead of calls to the C
    /// library's `fma`. The same results (`mul_add` is exactly rounded
    /// either way, given a correctly rounded C `fma`; unit test
    /// `fma_and_portable_paths_are_bit_identical`).
    #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
    #[target_feature(enable = "fma")]
    #[allow(unsafe_code)]
    unsafe fn advance_fma(&mut self, voltage: f64, period_secs: f64) {
        self.advance_portable(voltage, period_secs);
    }

    /// The body of [`Self::advance`], for any CPU.
    #[inline(always)]
    fn advance_portable(&mut self, voltage: f64, period_secs: f64) {
        let u = self.params.deadzone.output(voltage);
        let n = (period_secs / self.substep_secs).round().max(1.0) as u64;
        let h = period_secs / n as f64;
        let st = self.params.friction.stribeck;
        let (c_fc, c_fs, _) = self.cut_cache;
        if st.f_c.to_bits() != c_fc.to_bits() || st.f_s.to_bits() != c_fs.to_bits() {
            self.cut_cache = (st.f_c, st.f_s, stribeck_y_cut(st.f_c, st.f_s));
        }
        let kernel = Kernel::new(self, u, self.cut_cache.2);
        let mut x = StageInput {
            s: self.state,
            r: self.state.v * kernel.r_scale,
        };
        for _ in 0..n {
            let k1 = kernel.derivatives(&x);
            if let Some(stiffness) = kernel.split_stiffness(x.s.v, h) {
                let pieces = ((stiffness / 1.5).ceil() as u32).clamp(2, MAX_SPLIT);
                let hp = h / pieces as f64;
                x = kernel.rk4(&x, &k1, hp);
                for _ in 1..pieces {
                    let k1 = kernel.derivatives(&x);
                    x = kernel.rk4(&x, &k1, hp);
                }
                self.splits += 1;
            } else {
                x = kernel.rk4(&x, &k1, h);
            }
        }
        self.state = x.s;
        self.time_secs += period_secs;
    }
}

/// `1`, `-1` or `0` (also for NaN), as the model's `sgn`.
#[inline(always)]
fn sgn(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// The bound on `y = (v/v_s)^2 64/ln 2` beyond which the kernel takes
/// `g = F_c` without the `exp`: where `|F_s - F_c| e <= eps |F_c| / 8`,
/// which is at most a quarter ulp of `F_c` (`ulp(x) >= eps |x| / 2`), so
/// `F_c + (F_s - F_c) e` rounds to `F_c` exactly as the reference computes
/// it. Capped at `(v/v_s)^2 = 700` (`exp(-700)` is 1e-304) to stay inside
/// [`exp2_neg_64ths`]'s range; 0 when `F_s = F_c`, and no cut-off (700)
/// for non-finite parameters.
fn stribeck_y_cut(f_c: f64, f_s: f64) -> f64 {
    let f_diff = f_s - f_c;
    let r2_cut = if f_diff == 0.0 {
        0.0
    } else {
        -(0.125 * f64::EPSILON * f_c.abs() / f_diff.abs()).ln()
    };
    // f64::min: a NaN cut-off becomes 700
    r2_cut.min(700.0) * (R_SCALE * R_SCALE)
}

/// `sqrt(64 / ln 2)`.
const R_SCALE: f64 = 9.608_979_270_291_599;

/// `2^(-j/64)`, `j = 0..63`, correctly rounded (mpmath 1.3, 40 digits).
#[rustfmt::skip]
#[allow(clippy::approx_constant)] // entry 32 is 2^(-1/2), written like every other
const EXP2_NEG_64THS: [f64; 64] = [
    1.0,
    0.9892280131939755,
    0.9785720620877001,
    0.9680308967461472,
    0.9576032806985737,
    0.9472879907934828,
    0.93708381705515,
    0.9269895625416927,
    0.9170040432046712,
    0.9071260877501994,
    0.8973545375015536,
    0.8876882462632606,
    0.8781260801866497,
    0.8686669176368531,
    0.859309649061239,
    0.8500531768592617,
    0.8408964152537145,
    0.8318382901633682,
    0.8228777390769825,
    0.8140137109286739,
    0.8052451659746271,
    0.7965710756711335,
    0.7879904225539432,
    0.7795022001189185,
    0.7711054127039704,
    0.7627990753722692,
    0.7545822137967114,
    0.7464538641456324,
    0.7384130729697497,
    0.7304588970903235,
    0.7225904034885233,
    0.714806669195985,
    0.7071067811865476,
    0.6994898362691556,
    0.691954940981916,
    0.6845012114872953,
    0.6771277734684463,
    0.6698337620266515,
    0.6626183215798707,
    0.6554806057623822,
    0.6484197773255048,
    0.6414350080393891,
    0.6345254785958666,
    0.6276903785123455,
    0.620928906036742,
    0.614240268053435,
    0.6076236799902345,
    0.6010783657263515,
    0.5946035575013605,
    0.5881984958251406,
    0.5818624293887887,
    0.5755946149764913,
    0.5693943173783458,
    0.5632608093041209,
    0.5571933712979462,
    0.5511912916539204,
    0.5452538663326288,
    0.5393803988785599,
    0.5335702003384118,
    0.5278225891802786,
    0.5221368912137069,
    0.5165124395106142,
    0.5109485743270583,
    0.5054446430258502,
];

/// `2^(-y/64)` for `0 <= y < 64 * 1021` (the Stribeck curve's
/// `exp(-(v/v_s)^2)` with `y = (v/v_s)^2 64/ln 2`), inline: the table entry
/// `2^(-(k mod 64)/64)` scaled by `2^(-floor(k/64))` in its exponent bits,
/// times a degree-5 polynomial for the remaining `2^(-f/64)`, `|f| <= 1/2`,
/// `k = round(y)`. No special cases: the caller keeps `y` in range (NaN and
/// infinity never reach it). Within 3 eps (relative) of `f64::exp2(-y/64)` (unit test).
#[inline(always)]
fn exp2_neg_64ths(y: f64) -> f64 {
    // 1.5 * 2^52: adding it rounds to an integer
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    // exp(-f ln2/64) = sum (-ln2/64)^n f^n / n!, |f| <= 1/2: Taylor to f^5 (error < 3.5e-17)
    const A: [f64; 6] = [
        1.0,
        -0.010830424696249145,
        5.86490495505617e-05,
        -2.1173137155464776e-07,
        5.732851688640402e-10,
        -1.2417843701716925e-12,
    ];
    let shifted = y + SHIFT;
    // k = round(y) is the low mantissa bits of `shifted` (0 <= k < 2^51):
    // taken from the bits, not converted back, so the table lookup runs
    // in parallel with the polynomial
    let k = shifted.to_bits().wrapping_sub(SHIFT.to_bits());
    let f = y - (shifted - SHIFT); // exact, |f| <= 1/2
    let f2 = f * f;
    let p = A[5].mul_add(f, A[4]).mul_add(
        f2 * f2,
        A[3].mul_add(f, A[2]).mul_add(f2, A[1].mul_add(f, A[0])),
    );
    let t = EXP2_NEG_64THS[(k & 63) as usize];
    let scale = f64::from_bits(t.to_bits().wrapping_sub((k >> 6) << 52));
    scale * p
}

/// `sin x` for `|x| <= pi/2` (the elasto-plastic transition's argument):
/// `x P(x^2)` with `P` of degree 8, evaluated by Estrin's scheme (depth 4
/// instead of Horner's 9). Inline, it takes the call to the C library's
/// `sin` and its range reduction off the plant's serial chain (about 2 ms
/// of a 20 s `paper-sim` run). `P` approximates `sin(sqrt u)/sqrt u` on
/// `[0, (pi/2)^2]` to 3.3e-19 (mpmath 1.3, 40 digits:
/// `mpmath.chebyfit(lambda u: sin(sqrt(u))/sqrt(u), [0, (pi/2)**2], 9)`);
/// with rounding, within 3.4 ulp of `sin x` and 3.8e-16 absolute (unit
/// test against `f64::sin`). Beyond `pi/2` it degrades slowly; the caller's
/// argument leaves `[-pi/2, pi/2]` by rounding only.
#[inline(always)]
fn sin_half_pi(x: f64) -> f64 {
    const C: [f64; 9] = [
        1.0,
        -0.166_666_666_666_666_66,
        0.008_333_333_333_333_186,
        -0.000_198_412_698_412_086_76,
        2.755_731_921_122_960_6e-6,
        -2.505_210_689_056_952e-8,
        1.605_894_087_848_656e-10,
        -7.643_026_557_971_632e-13,
        2.721_574_942_298_344_3e-15,
    ];
    let u = x * x;
    let u2 = u * u;
    let u4 = u2 * u2;
    let q0 = C[3].mul_add(u, C[2]).mul_add(u2, C[1].mul_add(u, C[0]));
    let q1 = C[7].mul_add(u, C[6]).mul_add(u2, C[5].mul_add(u, C[4]));
    // x (q0 + u4 (q1 + C8 u4)), with x multiplied in early
    (x * u4).mul_add(C[8].mul_add(u4, q1), x * q0)
}

/// Taylor polynomials of `cos d - 1` and `sin d` are used for `|d|` below
/// this (rad); their truncation errors there are below 1.6e-22 and 5e-20,
/// far below an ulp of `cos q`.
const SMALL_ANGLE_RAD: f64 = 0.03;

/// A stage's state with `v / v_s`, carried so that `g` needs one multiply.
#[derive(Clone, Copy, Debug)]
struct StageInput {
    s: PlantState,
    r: f64,
}

/// A stage's derivatives `d`, with `d.v = p + q t` where `t` is the last
/// value of the stage's chain (`w` or `sin arg`, 0 when elastic): the next
/// stage forms its `v` from `p`, `q`, `t` rather than from `d.v`.
#[derive(Clone, Copy, Debug)]
struct Stage {
    d: PlantState,
    p: f64,
    q: f64,
    t: f64,
}

/// [`Plant::derivatives`] for one held period with its constants folded in:
/// the simulator's hot path (four evaluations per RK4 sub-step, 200,000
/// sub-steps in a 20 s run).
///
/// The same equations as [`Plant::derivatives`] (which calls the model's
/// reference functions in `bsmc_core::ElastoPlastic`) for finite states (a
/// non-finite state stays non-finite, not always the same NaN/inf), arranged for a short
/// dependency chain; each rearrangement changes results by at most a few
/// ulp (the unit test `kernel_matches_reference_derivatives` bounds it):
/// * `K_u u / J`, `m L g / J`, `sigma_i / J`, `1/v_s` are computed once
///   per period, so the derivative has one division by `g` (only where
///   `alpha > 0`; a second one in the transition) instead of five;
/// * `g(v) = F_c` exactly once `(F_s - F_c) exp(-(v/v_s)^2)` is below a
///   quarter ulp of `F_c` (it cannot change the rounded sum), without the
///   `exp` (see [`stribeck_y_cut`]);
/// * `exp(-(v/v_s)^2)` itself is [`exp2_neg_64ths`], inline (the C
///   library's `exp` is a call through a wrapper on the serial chain);
/// * the elasto-plastic transition's `sin` is [`sin_half_pi`], inline;
/// * `cos q` comes from `(sin q0, cos q0)` at the period's start angle `q0`
///   and `cos(q0 + d) = cos q0 cos d - sin q0 sin d` with Taylor polynomials
///   of `cos d`, `sin d` for `|d| < 0.03 rad`: one `sin_cos` per period
///   instead of 80 `cos` (a direct `cos` beyond).
#[derive(Clone, Copy, Debug)]
struct Kernel {
    /// `K_u u / J` (rad/s^2).
    drive: f64,
    /// `m L g / J` (rad/s^2), 0 without gravity.
    gravity: f64,
    /// `sigma0/J`, `sigma1/J`, `sigma2/J`: the friction torque's terms as accelerations.
    k0: f64,
    k1: f64,
    k2: f64,
    sigma0: f64,
    z_ba: f64,
    f_c: f64,
    /// `F_s - F_c`.
    f_diff: f64,
    /// `min(F_c, F_s)`: the least value of `g`.
    g_min: f64,
    /// `sqrt(64/ln 2) / v_s`: a stage carries `r = v r_scale`, so that
    /// `r^2 = (v/v_s)^2 64/ln 2` and `exp(-(v/v_s)^2) = 2^(-r^2/64)`.
    r_scale: f64,
    /// The transition's `arg = (n0 |z| - n1 - n2 e) / (d0 + (F_s - F_c) e)`:
    /// `n0 = pi sigma0`, `n1 = pi/2 (F_c + sigma0 z_ba)`, `n2 = pi/2 (F_s - F_c)`,
    /// `d0 = F_c - sigma0 z_ba`.
    arg_num0: f64,
    arg_num1: f64,
    arg_num2: f64,
    arg_den0: f64,
    /// `min(c, 700) 64/ln 2` where `(v/v_s)^2 = c` is the point beyond
    /// which `g = F_c` exactly: the same bound on `r^2`, within the range of
    /// [`exp2_neg_64ths`] (`exp(-700)` is 1e-304).
    y_cut: f64,
    adhesion: AdhesionModel,
    q0: f64,
    sin_q0: f64,
    cos_q0: f64,
}

impl Kernel {
    fn new(plant: &Plant, u: f64, y_cut: f64) -> Self {
        let p = &plant.params;
        let f = &p.friction;
        let st = &f.stribeck;
        let j = p.inertia_kg_m2(plant.mass_kg);
        let inv_j = 1.0 / j;
        let f_diff = st.f_s - st.f_c;
        let gravity = if p.gravity_enabled {
            plant.mass_kg * p.length_m * p.gravity_m_s2 * inv_j
        } else {
            0.0
        };
        let q0 = plant.state.q;
        let (sin_q0, cos_q0) = if gravity != 0.0 && q0.is_finite() {
            q0.sin_cos()
        } else {
            (0.0, 1.0)
        };
        Self {
            drive: p.torque_gain() * u * inv_j,
            gravity,
            k0: f.sigma0 * inv_j,
            k1: f.sigma1 * inv_j,
            k2: f.sigma2 * inv_j,
            sigma0: f.sigma0,
            z_ba: f.z_ba,
            f_c: st.f_c,
            f_diff,
            g_min: st.f_c.min(st.f_s),
            r_scale: R_SCALE / st.v_s,
            arg_num0: core::f64::consts::PI * f.sigma0,
            arg_num1: core::f64::consts::FRAC_PI_2 * (st.f_c + f.sigma0 * f.z_ba),
            arg_num2: core::f64::consts::FRAC_PI_2 * f_diff,
            arg_den0: st.f_c - f.sigma0 * f.z_ba,
            y_cut,
            adhesion: f.adhesion,
            q0,
            sin_q0,
            cos_q0,
        }
    }

    /// `g(v)` (Nm).
    #[inline(always)]
    fn g(&self, v: f64) -> f64 {
        self.f_c + self.f_diff * self.stribeck_e(v * self.r_scale)
    }

    /// `exp(-r^2)` for `r = v/v_s`, or 0 where it no longer changes `g`.
    #[inline(always)]
    fn stribeck_e(&self, r: f64) -> f64 {
        let y = r * r;
        if y < self.y_cut {
            exp2_neg_64ths(y)
        } else {
            0.0
        }
    }

    /// The sub-step's stiffness `sigma0 |v| h / g(v)` if it exceeds 1.5
    /// (and is finite): the sub-step must be split. Skips the `exp` when
    /// the bound `sigma0 |v| h / min g` already shows it does not.
    #[inline(always)]
    fn split_stiffness(&self, v: f64, h: f64) -> Option<f64> {
        let num = self.sigma0 * v.abs() * h;
        if num <= 1.5 * self.g_min {
            return None;
        }
        let stiffness = num / self.g(v);
        (stiffness > 1.5 && stiffness.is_finite()).then_some(stiffness)
    }

    /// `cos q`.
    #[inline(always)]
    fn cos_q(&self, q: f64) -> f64 {
        let d = q - self.q0;
        if d.abs() < SMALL_ANGLE_RAD {
            let d2 = d * d;
            let cos_m1 =
                -d2 * (0.5 - d2 * (1.0 / 24.0 - d2 * (1.0 / 720.0 - d2 * (1.0 / 40_320.0))));
            let sin_d = d * (1.0 - d2 * (1.0 / 6.0 - d2 * (1.0 / 120.0 - d2 * (1.0 / 5_040.0))));
            self.cos_q0 + (self.cos_q0 * cos_m1 - self.sin_q0 * sin_d)
        } else {
            q.cos()
        }
    }

    /// `(q', v', z')` at `x`, with `v'` as `p + q t` (see [`Stage`]).
    /// Arranged for a short dependency chain from `v` to `v'`: the chain
    /// through the four stages of a sub-step is what bounds its time, not
    /// the instruction count. With `e = exp(-(v/v_s)^2)`,
    /// `g = F_c + (F_s - F_c) e`, `w = sigma0 |v| z / g`, `k1 = sigma1/J` and
    /// `B = (K_u u - m L g cos q - sigma0 z - sigma2 v)/J`, `v' = B - k1 z'` and
    /// * elastic (`alpha = 0`): `z' = v`, `t = 0`;
    /// * sliding (`alpha = 1`): `z' = v - w`, `v' = (B - k1 v) + k1 w`, `t = w`;
    /// * transition, `alpha = (1 + sin arg)/2` with
    ///   `arg = pi (sigma0 |z| - (g + sigma0 z_ba)/2) / (g - sigma0 z_ba)`
    ///   written in `e`: `z' = (v - w/2) - (w/2) sin arg`,
    ///   `v' = (B - k1 v + k1 w/2) + (k1 w/2) sin arg`, `t = sin arg`.
    #[inline(always)]
    fn derivatives(&self, x: &StageInput) -> Stage {
        let (z, v) = (x.s.z, x.s.v);
        let grav = if self.gravity != 0.0 {
            self.gravity * self.cos_q(x.s.q)
        } else {
            0.0
        };
        let b = self.drive - grav - self.k0 * z - self.k2 * v;
        let stage = |zd: f64, p: f64, q: f64, t: f64| Stage {
            d: PlantState {
                q: v,
                v: p + q * t,
                z: zd,
            },
            p,
            q,
            t,
        };
        let sliding = |e: f64| {
            let w = self.sigma0 * v.abs() * z / self.f_diff.mul_add(e, self.f_c);
            stage(v - w, b - self.k1 * v, self.k1, w)
        };
        match self.adhesion {
            AdhesionModel::LuGre => sliding(self.stribeck_e(x.r)),
            AdhesionModel::ElastoPlastic => {
                let az = z.abs();
                if sgn(v) != sgn(z) || az <= self.z_ba {
                    stage(v, b - self.k1 * v, 0.0, 0.0)
                } else {
                    let e = self.stribeck_e(x.r);
                    let g = self.f_diff.mul_add(e, self.f_c);
                    // |z| >= z_ss = g / sigma0: alpha = 1
                    if self.sigma0 * az >= g {
                        sliding(e)
                    } else {
                        let arg = (-self.arg_num2).mul_add(e, self.arg_num0 * az - self.arg_num1)
                            / self.f_diff.mul_add(e, self.arg_den0);
                        let half_w = 0.5 * self.sigma0 * v.abs() * z / g;
                        let sin = sin_half_pi(arg);
                        let k1_half_w = self.k1 * half_w;
                        stage(
                            (v - half_w) - half_w * sin,
                            b - self.k1 * v + k1_half_w,
                            k1_half_w,
                            sin,
                        )
                    }
                }
            }
        }
    }

    /// `x0 + c k`, with `v` and `v/v_s` formed from `p + c q t` so that
    /// only one multiply-add follows `t`.
    #[inline(always)]
    fn stage_input(&self, x0: &StageInput, k: &Stage, c: f64) -> StageInput {
        let base = x0.s.v + c * k.p;
        let slope = c * k.q;
        StageInput {
            s: PlantState {
                q: x0.s.q + c * k.d.q,
                v: slope.mul_add(k.t, base),
                z: x0.s.z + c * k.d.z,
            },
            r: (slope * self.r_scale).mul_add(k.t, base * self.r_scale),
        }
    }

    /// One RK4 step of length `h` from `x`, whose derivatives are `k1`.
    #[inline(always)]
    fn rk4(&self, x: &StageInput, k1: &Stage, h: f64) -> StageInput {
        let k2 = self.derivatives(&self.stage_input(x, k1, 0.5 * h));
        let k3 = self.derivatives(&self.stage_input(x, &k2, 0.5 * h));
        let k4 = self.derivatives(&self.stage_input(x, &k3, h));
        let sixth = h / 6.0;
        let sum = |f: fn(&PlantState) -> f64| f(&k1.d) + 2.0 * f(&k2.d) + 2.0 * f(&k3.d);
        // v: the k4 term enters as p4 + q4 t4, as in `stage_input`
        let partial = Stage {
            d: PlantState {
                q: sum(|d| d.q) + k4.d.q,
                v: 0.0,
                z: sum(|d| d.z) + k4.d.z,
            },
            p: sum(|d| d.v) + k4.p,
            q: k4.q,
            t: k4.t,
        };
        self.stage_input(x, &partial, sixth)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The plant with gravity/LuGre as chosen, at state `s`, mass `m`.
    fn plant(gravity: bool, lugre: bool, s: PlantState, mass_kg: f64) -> Plant {
        plant_with(gravity, lugre, s, mass_kg, ElastoPlastic::paper())
    }

    /// [`plant`] with another friction model.
    fn plant_with(
        gravity: bool,
        lugre: bool,
        s: PlantState,
        mass_kg: f64,
        friction: ElastoPlastic<f64>,
    ) -> Plant {
        let mut params = LinkParams {
            gravity_enabled: gravity,
            friction,
            ..LinkParams::default()
        };
        if lugre {
            params = params.lugre();
        }
        let mut p = Plant::new(params, 0.0, 1e-4);
        p.set_state(s);
        p.set_mass_kg(mass_kg);
        p
    }

    /// Fixed RK4 on [`Plant::derivatives`] (the model's reference
    /// functions, nothing folded) with the same split rule: the oracle for
    /// [`Plant::advance`].
    fn reference_advance(p: &mut Plant, voltage: f64, period_secs: f64) {
        let u = p.params.deadzone.output(voltage);
        let n = (period_secs / p.substep_secs).round().max(1.0) as u64;
        let h = period_secs / n as f64;
        let rk4 = |p: &Plant, s: &PlantState, h: f64| {
            let add = |a: &PlantState, k: &PlantState, f: f64| PlantState {
                q: a.q + f * k.q,
                v: a.v + f * k.v,
                z: a.z + f * k.z,
            };
            let k1 = p.derivatives(s, u);
            let k2 = p.derivatives(&add(s, &k1, 0.5 * h), u);
            let k3 = p.derivatives(&add(s, &k2, 0.5 * h), u);
            let k4 = p.derivatives(&add(s, &k3, h), u);
            PlantState {
                q: s.q + h / 6.0 * (k1.q + 2.0 * k2.q + 2.0 * k3.q + k4.q),
                v: s.v + h / 6.0 * (k1.v + 2.0 * k2.v + 2.0 * k3.v + k4.v),
                z: s.z + h / 6.0 * (k1.z + 2.0 * k2.z + 2.0 * k3.z + k4.z),
            }
        };
        let mut s = p.state;
        for _ in 0..n {
            let stiffness = p.params.friction.bristle_rate(s.v) * h;
            if stiffness > 1.5 && stiffness.is_finite() {
                let pieces = ((stiffness / 1.5).ceil() as u32).clamp(2, MAX_SPLIT);
                for _ in 0..pieces {
                    s = rk4(p, &s, h / pieces as f64);
                }
                p.splits += 1;
            } else {
                s = rk4(p, &s, h);
            }
        }
        p.state = s;
        p.time_secs += period_secs;
    }

    /// Friction models around the paper's: `F_s` above, equal to and below
    /// `F_c`, `z_ba` from 0 to near its bound, `sigma1 = 0`, another `v_s`.
    fn friction() -> impl Strategy<Value = ElastoPlastic<f64>> {
        (
            prop_oneof![Just(0.06), Just(0.054), Just(0.045), Just(0.2)],
            prop_oneof![Just(0.5), Just(0.0), Just(0.95)],
            prop_oneof![Just(5.4), Just(0.0)],
            prop_oneof![Just(1e-3), Just(1e-2)],
        )
            .prop_map(|(f_s, zba, sigma1, v_s)| {
                let mut f = ElastoPlastic::<f64>::paper();
                f.stribeck.f_s = f_s;
                f.stribeck.v_s = v_s;
                f.sigma1 = sigma1;
                f.z_ba = zba * f.stribeck.f_c.min(f_s) / f.sigma0;
                f
            })
    }

    /// A friction model and states in each of its regimes: `z` in units of
    /// `min(F_c, F_s)/sigma0` (below `z_ba`: elastic; up to `g/sigma0`:
    /// transition; beyond: sliding), `v` in units of `v_s` (beyond ~6:
    /// `g = F_c`), either sign, and `q` near and far from a period's start.
    fn friction_and_state() -> impl Strategy<Value = (ElastoPlastic<f64>, PlantState)> {
        (
            friction(),
            -3.0..3.0f64,
            prop_oneof![-10.0..10.0f64, -1e3..1e3f64],
            -5.0..5.0f64,
        )
            .prop_map(|(f, q, v, z)| {
                let s = PlantState {
                    q,
                    v: v * f.stribeck.v_s,
                    z: z * f.stribeck.f_c.min(f.stribeck.f_s) / f.sigma0,
                };
                (f, s)
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(20_000))]

        /// The kernel's derivatives equal the reference ones to 4e-15 of the
        /// magnitude of their terms (a few ulp of the largest term): every
        /// regime, gravity on/off, LuGre, payload masses, the small-angle
        /// `cos` near and far from the anchor.
        #[test]
        fn kernel_matches_reference_derivatives(
            (fr, s) in friction_and_state(),
            anchor_offset in prop_oneof![-0.05..0.05f64, -2.0..2.0f64],
            volts in -24.0..24.0f64,
            gravity in any::<bool>(),
            lugre in any::<bool>(),
            mass_kg in 0.5..3.0f64,
        ) {
            let anchor = PlantState { q: s.q + anchor_offset, ..s };
            let p = plant_with(gravity, lugre, anchor, mass_kg, fr);
            let u = p.params.deadzone.output(volts);
            let st = fr.stribeck;
            let kernel = Kernel::new(&p, u, stribeck_y_cut(st.f_c, st.f_s));
            let k = kernel.derivatives(&StageInput { s, r: s.v * kernel.r_scale });
            let want = p.derivatives(&s, u);
            prop_assert_eq!(k.d.q, want.q);
            let f = &p.params.friction;
            let w = f.sigma0 * s.v.abs() * s.z.abs() / f.stribeck.g(s.v);
            let z_scale = s.v.abs() + w;
            prop_assert!(
                (k.d.z - want.z).abs() <= 4e-15 * z_scale,
                "z': kernel {} reference {} (scale {z_scale})", k.d.z, want.z
            );
            let j = p.params.inertia_kg_m2(mass_kg);
            let v_scale = (p.params.torque_gain() * u.abs()
                + mass_kg * p.params.length_m * p.params.gravity_m_s2
                + f.sigma0 * s.z.abs()
                + f.sigma1 * z_scale
                + f.sigma2 * s.v.abs())
                / j;
            prop_assert!(
                (k.d.v - want.v).abs() <= 4e-15 * v_scale,
                "v': kernel {} reference {} (scale {v_scale})", k.d.v, want.v
            );
        }

        /// The next stage's input: `v` and the carried `r = v r_scale`
        /// formed from `p + q t` agree with `x0 + c k` and with `v r_scale`
        /// to a few ulp of their terms.
        #[test]
        fn stage_input_matches_plain_update(
            (fr, s) in friction_and_state(),
            lugre in any::<bool>(),
            c in prop_oneof![Just(5e-5), Just(1e-4), 1e-7..1e-3f64],
        ) {
            let p = plant_with(true, lugre, s, 1.0, fr);
            let st = fr.stribeck;
            let kernel = Kernel::new(&p, 3.0, stribeck_y_cut(st.f_c, st.f_s));
            let x0 = StageInput { s, r: s.v * kernel.r_scale };
            let k = kernel.derivatives(&x0);
            let x = kernel.stage_input(&x0, &k, c);
            let scale = s.v.abs() + c * (k.p.abs() + (k.q * k.t).abs());
            prop_assert!((x.s.v - (s.v + c * k.d.v)).abs() <= 8.0 * f64::EPSILON * scale);
            prop_assert!(
                (x.r - x.s.v * kernel.r_scale).abs() <= 8.0 * f64::EPSILON * scale * kernel.r_scale
            );
            prop_assert_eq!(x.s.q, s.q + c * k.d.q);
            prop_assert_eq!(x.s.z, s.z + c * k.d.z);
        }

        /// The split test: `split_stiffness` says "split" exactly when the
        /// reference `bristle_rate(v) h > 1.5` (up to rounding at 1.5), with
        /// the same stiffness.
        #[test]
        fn split_stiffness_matches_bristle_rate(
            (fr, s) in friction_and_state(),
            h in prop_oneof![Just(1e-4), Just(1e-5), Just(1e-3)],
        ) {
            let p = plant_with(true, false, s, 1.0, fr);
            let st = fr.stribeck;
            let kernel = Kernel::new(&p, 0.0, stribeck_y_cut(st.f_c, st.f_s));
            let want = fr.bristle_rate(s.v) * h;
            match kernel.split_stiffness(s.v, h) {
                Some(got) => {
                    prop_assert!(want > 1.5 * (1.0 - 1e-14), "{got} vs {want}");
                    prop_assert!((got - want).abs() <= 1e-14 * want, "{got} vs {want}");
                }
                None => prop_assert!(want <= 1.5 * (1.0 + 1e-14), "missed a split: {want}"),
            }
        }
    }

    /// The inline `sin` against the C library's over its range and a little beyond.
    #[test]
    fn sin_half_pi_matches_std() {
        let half_pi = core::f64::consts::FRAC_PI_2;
        let mut worst_ulp: f64 = 0.0;
        let mut worst_abs: f64 = 0.0;
        let n = 200_000;
        for k in 0..=n {
            let x = -half_pi * 1.001 + 2.002 * half_pi * k as f64 / n as f64;
            for x in [x, x * 1e-3, x * 1e-9] {
                let (got, want) = (sin_half_pi(x), x.sin());
                let err = (got - want).abs();
                worst_abs = worst_abs.max(err);
                if want != 0.0 {
                    worst_ulp = worst_ulp.max(err / (f64::EPSILON * want.abs()));
                }
            }
        }
        assert_eq!(sin_half_pi(0.0), 0.0);
        assert!(
            worst_ulp <= 4.0 && worst_abs <= 4.5e-16,
            "{worst_ulp} ulp, {worst_abs:e}"
        );
    }

    /// The inline `2^(-y/64)` against the C library's `exp2` over the
    /// whole range the kernel uses (`y = x 64/ln 2` for `exp(-x)`,
    /// `0 <= x <= 700`; `y/64` is exact, so both see the same argument).
    #[test]
    fn exp2_neg_64ths_matches_std() {
        let mut worst: f64 = 0.0;
        let n = 1_000_000;
        let y_max = 700.0 * R_SCALE * R_SCALE;
        for k in 0..=n {
            // dense near 0 (the top of the Stribeck curve), uniform to the end
            let t = k as f64 / n as f64;
            for y in [36.0 * R_SCALE * R_SCALE * t * t, y_max * t, 3.0 * t] {
                let want = (-(y / 64.0)).exp2();
                let got = exp2_neg_64ths(y);
                worst = worst.max((got - want).abs() / (f64::EPSILON * want));
            }
        }
        assert_eq!(exp2_neg_64ths(0.0), 1.0);
        assert_eq!(exp2_neg_64ths(64.0), 0.5);
        assert!(worst <= 3.0, "{worst} eps");
    }

    /// `g = F_c` beyond the cut-off exactly as the reference computes it.
    #[test]
    fn stribeck_cutoff_does_not_change_g() {
        let p = plant(true, false, PlantState::default(), 1.0);
        let st = p.params.friction.stribeck;
        let kernel = Kernel::new(&p, 0.0, stribeck_y_cut(st.f_c, st.f_s));
        let st = p.params.friction.stribeck;
        let r2_cut = kernel.y_cut / (R_SCALE * R_SCALE);
        assert!(r2_cut > 30.0 && r2_cut < 40.0, "{r2_cut}");
        let r_cut = r2_cut.sqrt();
        for k in 0..1000 {
            let r = r_cut * (1.0 + k as f64 * 1e-3);
            assert_eq!(st.g(r * st.v_s), st.f_c, "r = {r}");
            assert_eq!(kernel.g(r * st.v_s), st.f_c);
        }
    }

    /// `advance` (on x86 with FMA: the copy with inline FMA instructions)
    /// and the portable copy (each `mul_add` a call to the C library's
    /// `fma`) give the same bits. On such a CPU this compares the inline
    /// instructions with glibc's `fma`, which uses the same instruction: it
    /// checks that no `mul_add` is lowered differently in the two copies and
    /// that dispatching changes nothing. On a CPU without FMA both are the
    /// portable copy and the test checks determinism only; that glibc's
    /// software `fma` is correctly rounded is glibc's guarantee.
    #[test]
    fn fma_and_portable_paths_are_bit_identical() {
        for (gravity, lugre) in [(true, false), (false, false), (true, true)] {
            let start = PlantState {
                q: 0.3,
                v: 0.0,
                z: 0.0,
            };
            let mut a = plant(gravity, lugre, start, 1.0);
            let mut b = a.clone();
            for k in 0..2000 {
                let t = k as f64 * 0.002;
                let volts = 6.0 * (2.0 * t).sin() + 1.5 * (37.0 * t).sin();
                a.advance(volts, 0.002);
                b.advance_portable(volts, 0.002);
                assert_eq!(a.state, b.state, "period {k}");
            }
            assert_eq!(a.splits, b.splits);
        }
    }

    /// Whole periods: `advance` follows the reference RK4 to 1e-12 rad (and
    /// 1e-9 rad/s, 1e-12 rad of bristle deflection) over 4 s, with and
    /// without gravity, elasto-plastic and LuGre, for two drives: a voltage
    /// sweeping through the deadzone into fast sliding (split sub-steps),
    /// and a gravity-compensated torque of +-1.3 F_c (stick, presliding,
    /// breakaway, slow sliding: the Stribeck region); a payload change at
    /// 2 s. Together the elasto-plastic runs visit every friction regime
    /// (checked at the period starts).
    #[test]
    fn advance_follows_reference_rk4() {
        for (gravity, lugre) in [(true, false), (false, false), (true, true)] {
            // elastic, transition, sliding, g = F_c (|v| beyond the cut-off)
            let mut seen = [0u32; 4];
            for stick_slip in [false, true] {
                let start = PlantState {
                    q: 0.3,
                    v: 0.0,
                    z: 0.0,
                };
                let mut fast = plant(gravity, lugre, start, 1.0);
                let mut slow = fast.clone();
                let (mut max_dq, mut max_dv, mut max_dz): (f64, f64, f64) = (0.0, 0.0, 0.0);
                let mut max_q: f64 = 0.0;
                let f = fast.params.friction;
                let ku = fast.params.torque_gain();
                let dz = fast.params.deadzone.as_estimate();
                for k in 0..2000 {
                    if k == 1000 {
                        fast.set_mass_kg(1.6);
                        slow.set_mass_kg(1.6);
                    }
                    let t = k as f64 * 0.002;
                    let volts = if stick_slip {
                        let torque = fast.gravity_torque(fast.state.q)
                            + 1.3 * f.stribeck.f_c * (std::f64::consts::PI * t).sin();
                        dz.inverse(torque / ku)
                    } else {
                        6.0 * (2.0 * t).sin() + 1.5 * (37.0 * t).sin()
                    };
                    fast.advance(volts, 0.002);
                    reference_advance(&mut slow, volts, 0.002);
                    let (a, b) = (fast.state, slow.state);
                    max_dq = max_dq.max((a.q - b.q).abs());
                    max_dv = max_dv.max((a.v - b.v).abs());
                    max_dz = max_dz.max((a.z - b.z).abs());
                    max_q = max_q.max((a.q - start.q).abs());
                    let az = b.z.abs();
                    let regime = if sgn(b.v) != sgn(b.z) || az <= f.z_ba {
                        0
                    } else if az < f.z_ss(b.v) {
                        1
                    } else {
                        2
                    };
                    seen[regime] += 1;
                    if (b.v / f.stribeck.v_s).abs() > 6.5 {
                        seen[3] += 1;
                    }
                }
                assert!(max_q > 1e-3, "the link hardly moved: {max_q}");
                assert!(fast.splits == slow.splits);
                if !stick_slip {
                    assert!(fast.splits > 0);
                }
                assert!(
                    max_dq < 1e-12 && max_dv < 1e-9 && max_dz < 1e-12,
                    "gravity {gravity} lugre {lugre} stick-slip {stick_slip}: \
                     {max_dq:e} rad, {max_dv:e} rad/s, {max_dz:e} rad"
                );
            }
            if !lugre {
                assert!(seen.iter().all(|&n| n > 50), "regimes visited: {seen:?}");
            }
        }
    }
}
