//! The Tavares (UFRJ) breakage model's particle laws (docs/physics.md §4): the size-dependent,
//! upper-truncated log-normal distribution of the specific fracture energy, the damage a
//! particle accumulates from stressing below its fracture energy, the t10 of its progeny and the
//! progeny's sizes. (Placing the fragments in the parent's volume is not here yet.)
//!
//! The progeny's size distribution is the documented simpler family docs/physics.md §4 allows: the
//! Gaudin–Schuhmann power law through t10, P(x) = (x/d)^m with m = −log10(t10), the mass
//! fraction of the progeny finer than x (P(d/10) = t10, P(d) = 1).

use crate::sphere_volume_m3;
use crate::DemError;

/// The model's parameters (docs/physics.md §4).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TavaresParameters {
    /// E∞, the fracture energy of very large particles, J/kg.
    pub e_inf_j_per_kg: f64,
    /// d0, the size scale of the fracture energy, m.
    pub d0_m: f64,
    /// φ, the size exponent of the fracture energy.
    pub phi: f64,
    /// σ, the log-normal's standard deviation.
    pub sigma: f64,
    /// Emax / E50, the truncation of the distribution.
    pub e_max_over_e50: f64,
    /// γ, the damage exponent.
    pub gamma: f64,
    /// A, the largest t10 (a fraction, 0.68 for 68 %).
    pub t10_max: f64,
    /// b', the t10 rate per E/E50.
    pub b_prime: f64,
    /// Dmin, the smallest particle size of the simulation (no fragment below it is inserted), m.
    pub d_min_m: f64,
}

impl TavaresParameters {
    /// The pellet feed's values (docs/physics.md §4).
    pub const PELLET_FEED: TavaresParameters = TavaresParameters {
        e_inf_j_per_kg: 500.0,
        d0_m: 0.075,
        phi: 0.35,
        sigma: 0.8,
        e_max_over_e50: 4.0,
        gamma: 5.0,
        t10_max: 0.68,
        b_prime: 0.03,
        d_min_m: 1.2e-3,
    };

    /// Checks that every parameter is finite and positive, Emax/E50 > 1 and A ≤ 1.
    pub fn validate(&self) -> Result<(), DemError> {
        for (name, v) in [
            ("e_inf_j_per_kg", self.e_inf_j_per_kg),
            ("d0_m", self.d0_m),
            ("phi", self.phi),
            ("sigma", self.sigma),
            ("gamma", self.gamma),
            ("t10_max", self.t10_max),
            ("b_prime", self.b_prime),
            ("d_min_m", self.d_min_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(DemError::InvalidInput(format!(
                    "breakage parameter {name} = {v} must be finite and > 0"
                )));
            }
        }
        if !(self.e_max_over_e50.is_finite() && self.e_max_over_e50 > 1.0) {
            return Err(DemError::InvalidInput(format!(
                "breakage parameter e_max_over_e50 = {} must be > 1",
                self.e_max_over_e50
            )));
        }
        if self.t10_max > 1.0 {
            return Err(DemError::InvalidInput(format!(
                "breakage parameter t10_max = {} must be at most 1",
                self.t10_max
            )));
        }
        Ok(())
    }

    /// E50(d) = E∞ [1 + (d0/d)^φ], the median specific fracture energy of size `d_m`, J/kg.
    pub fn median_fracture_energy_j_per_kg(&self, d_m: f64) -> f64 {
        self.e_inf_j_per_kg * (1.0 + (self.d0_m / d_m).powf(self.phi))
    }

    /// P(E): the fraction of particles of size `d_m` whose fracture energy is below `e_j_per_kg`
    /// (the upper-truncated log-normal: E* = Emax E/(Emax − E)).
    pub fn fracture_probability(&self, e_j_per_kg: f64, d_m: f64) -> f64 {
        let e50 = self.median_fracture_energy_j_per_kg(d_m);
        let e_max = self.e_max_over_e50 * e50;
        if e_j_per_kg <= 0.0 {
            return 0.0;
        }
        if e_j_per_kg >= e_max {
            return 1.0;
        }
        let star = |e: f64| e_max * e / (e_max - e);
        let z = (star(e_j_per_kg) / star(e50)).ln() / (std::f64::consts::SQRT_2 * self.sigma);
        0.5 * (1.0 + libm::erf(z))
    }

    /// The fracture energy of a particle of size `d_m` at the quantile `u` in (0, 1) of its
    /// distribution (inverse-transform sampling: `u` uniform gives P(E)), J/kg.
    pub fn fracture_energy_j_per_kg(&self, d_m: f64, u: f64) -> f64 {
        let e50 = self.median_fracture_energy_j_per_kg(d_m);
        let e_max = self.e_max_over_e50 * e50;
        let star50 = e_max * e50 / (e_max - e50);
        let star = star50 * (self.sigma * standard_normal_quantile(u)).exp();
        e_max * star / (e_max + star)
    }

    /// The damage D in [0, 1) of a particle stressed with `e_j_per_kg` below its fracture energy
    /// `em_j_per_kg`: the root of D = [2γ/(2γ − 5D + 5) · E/Em]^{2γ/5} (bisection); its fracture
    /// energy then falls to Em (1 − D).
    pub fn damage(&self, e_j_per_kg: f64, em_j_per_kg: f64) -> f64 {
        let ratio = (e_j_per_kg / em_j_per_kg).clamp(0.0, 1.0);
        if ratio == 0.0 {
            return 0.0;
        }
        let g = self.gamma;
        let residual = |d: f64| (2.0 * g / (2.0 * g - 5.0 * d + 5.0) * ratio).powf(0.4 * g) - d;
        // residual(0) ≥ 0 and residual(1) = ratio^{2γ/5} − 1 ≤ 0: the smallest root lies between.
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if residual(mid) > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }

    /// t10 = A [1 − exp(−b' E/E50)] of the progeny of a particle of size `d_m` broken by the
    /// specific energy `e_j_per_kg` (a mass fraction).
    pub fn t10(&self, e_j_per_kg: f64, d_m: f64) -> f64 {
        let e50 = self.median_fracture_energy_j_per_kg(d_m);
        self.t10_max * (1.0 - (-self.b_prime * e_j_per_kg / e50).exp())
    }
}

/// The fragments of one breakage event: those inserted and the mass left to the fines ledger.
#[derive(Clone, Debug, PartialEq)]
pub struct Progeny {
    /// Diameters of the fragments to insert (each ≥ Dmin), m.
    pub diameters_m: Vec<f64>,
    /// Volume of the progeny below Dmin (the fines ledger), m³; with the parent's volume and the
    /// fragments' it balances to round-off.
    pub fines_volume_m3: f64,
}

/// Mass fraction finer than `size_m` of the progeny of a parent of diameter `parent_m` broken
/// with `t10`: the power law P(x) = (x/d)^m, m = −log10(t10), at most 1.
pub fn progeny_passing(parent_m: f64, t10: f64, size_m: f64) -> f64 {
    let m = -t10.clamp(1e-12, 1.0 - 1e-12).log10();
    (size_m / parent_m).clamp(0.0, 1.0).powf(m)
}

/// The progeny of a parent of diameter `parent_m` broken with `t10` (in (0, 1)): the power law
/// P(x) = (x/d)^m, m = −log10(t10). The mass below `d_min_m` goes to the ledger. The rest is laid
/// out in √2 size classes from d down to Dmin: each class's mass (plus what the class above left)
/// is filled with fragments drawn from the law's number distribution inside the class
/// (`next_uniform` gives uniform numbers in [0, 1)) while the next one fits, and what is left
/// passes to the class below, the last class's remainder to the ledger: no mass is lost.
pub fn progeny(
    parent_m: f64,
    t10: f64,
    d_min_m: f64,
    mut next_uniform: impl FnMut() -> f64,
) -> Progeny {
    let parent_volume_m3 = sphere_volume_m3(parent_m);
    if d_min_m >= parent_m {
        return Progeny {
            diameters_m: Vec::new(),
            fines_volume_m3: parent_volume_m3,
        };
    }
    let m = -t10.clamp(1e-12, 1.0 - 1e-12).log10();
    let passing = |x: f64| progeny_passing(parent_m, t10, x);
    // Number density ∝ x^(m − 4) on [lo, hi): inverse transform of its integral.
    let k = m - 3.0;
    let draw = |lo: f64, hi: f64, u: f64| {
        if k.abs() < 1e-9 {
            lo * (hi / lo).powf(u)
        } else {
            (lo.powf(k) + u * (hi.powf(k) - lo.powf(k))).powf(1.0 / k)
        }
    };
    let mut diameters_m = Vec::new();
    let mut carried_m3 = 0.0;
    let mut upper_m = parent_m;
    while upper_m > d_min_m {
        let lower_m = (upper_m / std::f64::consts::SQRT_2).max(d_min_m);
        let mut left_m3 = parent_volume_m3 * (passing(upper_m) - passing(lower_m)) + carried_m3;
        loop {
            let d = draw(lower_m, upper_m, next_uniform());
            let v = sphere_volume_m3(d);
            if v > left_m3 {
                break;
            }
            diameters_m.push(d);
            left_m3 -= v;
        }
        carried_m3 = left_m3;
        upper_m = lower_m;
    }
    Progeny {
        diameters_m,
        fines_volume_m3: parent_volume_m3 * passing(d_min_m) + carried_m3,
    }
}

/// Φ⁻¹(u), the standard normal quantile of `u` in (0, 1): Acklam's rational approximation refined
/// by one Halley step on erfc (to about machine precision).
pub fn standard_normal_quantile(u: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.38357751867269e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] = [
        -5.447609879822406e1,
        1.615858368580409e2,
        -1.556989798598866e2,
        6.680131188771972e1,
        -1.328068155288572e1,
    ];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [
        7.784695709041462e-3,
        3.224671290700398e-1,
        2.445134137142996,
        3.754408661907416,
    ];
    let u = u.clamp(f64::MIN_POSITIVE, 1.0 - f64::EPSILON);
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    let x = if u < 0.02425 {
        tail((-2.0 * u.ln()).sqrt())
    } else if u > 1.0 - 0.02425 {
        -tail((-2.0 * (1.0 - u).ln()).sqrt())
    } else {
        let q = u - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    };
    // Halley: e = Φ(x) − u, Φ(x) = ½ erfc(−x/√2).
    let e = 0.5 * libm::erfc(-x / std::f64::consts::SQRT_2) - u;
    let step = e * (2.0 * std::f64::consts::PI).sqrt() * (0.5 * x * x).exp();
    x - step / (1.0 + 0.5 * x * step)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    const P: TavaresParameters = TavaresParameters::PELLET_FEED;

    #[test]
    fn the_median_fracture_energy_matches_the_worked_values() {
        // docs/physics.md §4: 6.8 mm → 1658 J/kg, 1.2 mm → 2626 J/kg.
        assert!((P.median_fracture_energy_j_per_kg(6.8e-3) - 1658.0).abs() < 1.0);
        assert!((P.median_fracture_energy_j_per_kg(1.2e-3) - 2626.0).abs() < 1.0);
        assert!(
            (P.fracture_probability(P.median_fracture_energy_j_per_kg(0.005), 0.005) - 0.5).abs()
                < 1e-15
        );
        P.validate().unwrap();
        assert!(TavaresParameters {
            e_max_over_e50: 1.0,
            ..P
        }
        .validate()
        .is_err());
    }

    #[test]
    fn the_normal_quantile_inverts_the_normal_distribution() {
        for u in [1e-10, 1e-4, 0.01, 0.2, 0.5, 0.7, 0.99, 1.0 - 1e-6] {
            let x = standard_normal_quantile(u);
            let back = 0.5 * libm::erfc(-x / std::f64::consts::SQRT_2);
            assert!((back / u - 1.0).abs() < 1e-12, "u {u}: Φ(Φ⁻¹(u)) = {back}");
        }
    }

    /// Inverse-transform samples follow P(E): the Kolmogorov–Smirnov distance of 20 000 draws
    /// stays below its 0.1 % critical value 1.95/√n.
    #[test]
    fn sampled_fracture_energies_follow_the_truncated_log_normal() {
        let d_m = 6.8e-3;
        let n = 20_000;
        let mut rng = SplitMix64::new(20261215);
        let mut e: Vec<f64> = (0..n)
            .map(|_| P.fracture_energy_j_per_kg(d_m, rng.next_f64()))
            .collect();
        e.sort_by(f64::total_cmp);
        let e_max = P.e_max_over_e50 * P.median_fracture_energy_j_per_kg(d_m);
        assert!(e[n - 1] < e_max, "a sample above the truncation");
        let ks = e
            .iter()
            .enumerate()
            .map(|(k, &x)| {
                let p = P.fracture_probability(x, d_m);
                (p - k as f64 / n as f64)
                    .abs()
                    .max((p - (k + 1) as f64 / n as f64).abs())
            })
            .fold(0.0, f64::max);
        assert!(ks < 1.95 / (n as f64).sqrt(), "KS distance {ks}");
        // And the quantile function inverts P(E) exactly.
        for u in [0.05, 0.5, 0.95] {
            let x = P.fracture_energy_j_per_kg(d_m, u);
            assert!((P.fracture_probability(x, d_m) - u).abs() < 1e-12);
        }
    }

    #[test]
    fn the_damage_solves_its_equation() {
        let g = P.gamma;
        let mut previous = 0.0;
        for ratio in [0.1, 0.3, 0.5, 0.7, 0.9, 0.99] {
            let d = P.damage(ratio * 1000.0, 1000.0);
            let rhs = (2.0 * g / (2.0 * g - 5.0 * d + 5.0) * ratio).powf(0.4 * g);
            assert!((d - rhs).abs() < 1e-12, "E/Em {ratio}: D {d} vs {rhs}");
            assert!(d > previous && d < 1.0);
            previous = d;
        }
        assert_eq!(P.damage(0.0, 1000.0), 0.0);
    }

    #[test]
    fn the_progeny_conserves_the_parent_and_follows_its_t10() {
        let mut rng = SplitMix64::new(7);
        // 20 mm: d/10 lies above Dmin (1.2 mm), so t10 is seen among the fragments.
        let parent = 0.02;
        let v0 = sphere_volume_m3(parent);
        let (mut finer_m3, mut total_m3) = (0.0, 0.0);
        for _ in 0..400 {
            let p = progeny(parent, 0.2, P.d_min_m, || rng.next_f64());
            let inserted: f64 = p.diameters_m.iter().map(|&d| sphere_volume_m3(d)).sum();
            // Every event balances to round-off.
            assert!(((inserted + p.fines_volume_m3) / v0 - 1.0).abs() < 1e-12);
            assert!(p.diameters_m.iter().all(|&d| d >= P.d_min_m && d <= parent));
            finer_m3 += p.fines_volume_m3
                + p.diameters_m
                    .iter()
                    .filter(|&&d| d < 0.1 * parent)
                    .map(|&d| sphere_volume_m3(d))
                    .sum::<f64>();
            total_m3 += v0;
        }
        // The mass finer than d/10 over 400 events: t10 = 0.2 to 0.01 (measured 0.2013).
        let t10 = finer_m3 / total_m3;
        assert!((t10 - 0.2).abs() < 0.01, "t10 of the progeny {t10}");
        // A parent below Dmin goes to the ledger whole.
        let p = progeny(0.001, 0.2, P.d_min_m, || 0.5);
        assert!(p.diameters_m.is_empty() && p.fines_volume_m3 == sphere_volume_m3(0.001));
    }

    #[test]
    fn t10_rises_to_its_limit() {
        let d = 6.8e-3;
        let e50 = P.median_fracture_energy_j_per_kg(d);
        assert!((P.t10(e50, d) - 0.68 * (1.0 - (-0.03f64).exp())).abs() < 1e-15);
        assert!((P.t10(1e9, d) - 0.68).abs() < 1e-12);
        assert_eq!(P.t10(0.0, d), 0.0);
    }
}
