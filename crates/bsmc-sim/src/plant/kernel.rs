//! The plant's per-period integration kernel: [`super::Plant::derivatives`]
//! with the constants of one held period folded in and the operations
//! ordered for a short dependency chain, with inline `exp` and `sin`
//! polynomials (see the module docs of [`super`]).

use bsmc_core::AdhesionModel;

use super::{Plant, PlantState};

/// `1`, `-1` or `0` (also for NaN), as the model's `sgn`.
#[inline(always)]
pub(super) fn sgn(x: f64) -> f64 {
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
pub(super) fn stribeck_y_cut(f_c: f64, f_s: f64) -> f64 {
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
pub(super) const R_SCALE: f64 = 9.608_979_270_291_599;

/// `2^(-j/64)`, `j = 0..63`, correctly rounded (mpmath 1.3, 40 digits).
#[rustfmt::skip]
#[allow(clippy::approx_constant)] // entry 32 is 2^(-1/2), written like every other
pub(super) const EXP2_NEG_64THS: [f64; 64] = [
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
pub(super) fn exp2_neg_64ths(y: f64) -> f64 {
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
pub(super) fn sin_half_pi(x: f64) -> f64 {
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
pub(super) const SMALL_ANGLE_RAD: f64 = 0.03;

/// A stage's state with `v / v_s`, carried so that `g` needs one multiply.
#[derive(Clone, Copy, Debug)]
pub(super) struct StageInput {
    pub(super) s: PlantState,
    pub(super) r: f64,
}

/// A stage's derivatives `d`, with `d.v = p + q t` where `t` is the last
/// value of the stage's chain (`w` or `sin arg`, 0 when elastic): the next
/// stage forms its `v` from `p`, `q`, `t` rather than from `d.v`.
#[derive(Clone, Copy, Debug)]
pub(super) struct Stage {
    pub(super) d: PlantState,
    pub(super) p: f64,
    pub(super) q: f64,
    pub(super) t: f64,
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
pub(super) struct Kernel {
    /// `K_u u / J` (rad/s^2).
    pub(super) drive: f64,
    /// `tau_g / J` (rad/s^2), 0 without gravity.
    pub(super) gravity: f64,
    /// `sigma0/J`, `sigma1/J`, `sigma2/J`: the friction torque's terms as accelerations.
    pub(super) k0: f64,
    pub(super) k1: f64,
    pub(super) k2: f64,
    pub(super) sigma0: f64,
    pub(super) z_ba: f64,
    pub(super) f_c: f64,
    /// `F_s - F_c`.
    pub(super) f_diff: f64,
    /// `min(F_c, F_s)`: the least value of `g`.
    pub(super) g_min: f64,
    /// `sqrt(64/ln 2) / v_s`: a stage carries `r = v r_scale`, so that
    /// `r^2 = (v/v_s)^2 64/ln 2` and `exp(-(v/v_s)^2) = 2^(-r^2/64)`.
    pub(super) r_scale: f64,
    /// The transition's `arg = (n0 |z| - n1 - n2 e) / (d0 + (F_s - F_c) e)`:
    /// `n0 = pi sigma0`, `n1 = pi/2 (F_c + sigma0 z_ba)`, `n2 = pi/2 (F_s - F_c)`,
    /// `d0 = F_c - sigma0 z_ba`.
    pub(super) arg_num0: f64,
    pub(super) arg_num1: f64,
    pub(super) arg_num2: f64,
    pub(super) arg_den0: f64,
    /// `min(c, 700) 64/ln 2` where `(v/v_s)^2 = c` is the point beyond
    /// which `g = F_c` exactly: the same bound on `r^2`, within the range of
    /// [`exp2_neg_64ths`] (`exp(-700)` is 1e-304).
    pub(super) y_cut: f64,
    pub(super) adhesion: AdhesionModel,
    pub(super) q0: f64,
    pub(super) sin_q0: f64,
    pub(super) cos_q0: f64,
}

impl Kernel {
    pub(super) fn new(plant: &Plant, u: f64, y_cut: f64) -> Self {
        let p = &plant.params;
        let f = &p.friction;
        let st = &f.stribeck;
        let j = p.inertia_kg_m2(plant.mass_kg);
        let inv_j = 1.0 / j;
        let f_diff = st.f_s - st.f_c;
        let gravity = if p.gravity_enabled {
            p.gravity_torque_peak_nm(plant.mass_kg) * inv_j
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
    pub(super) fn g(&self, v: f64) -> f64 {
        self.f_c + self.f_diff * self.stribeck_e(v * self.r_scale)
    }

    /// `exp(-r^2)` for `r = v/v_s`, or 0 where it no longer changes `g`.
    #[inline(always)]
    pub(super) fn stribeck_e(&self, r: f64) -> f64 {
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
    pub(super) fn split_stiffness(&self, v: f64, h: f64) -> Option<f64> {
        let num = self.sigma0 * v.abs() * h;
        if num <= 1.5 * self.g_min {
            return None;
        }
        let stiffness = num / self.g(v);
        (stiffness > 1.5 && stiffness.is_finite()).then_some(stiffness)
    }

    /// `cos q`.
    #[inline(always)]
    pub(super) fn cos_q(&self, q: f64) -> f64 {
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
    pub(super) fn derivatives(&self, x: &StageInput) -> Stage {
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
    pub(super) fn stage_input(&self, x0: &StageInput, k: &Stage, c: f64) -> StageInput {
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
    pub(super) fn rk4(&self, x: &StageInput, k1: &Stage, h: f64) -> StageInput {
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
