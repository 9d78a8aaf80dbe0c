//! A simulator of constant-rate-biased RLG runs, realistic enough to test
//! the analysis on (docs/DESIGN.md §2):
//!
//! - the pulse counter is cumulative and sampled at each 360° trigger, so the
//!   counts N_i are integers whose quantization does not accumulate in Θ;
//! - most noise is *white angle noise* (trigger/readout jitter) that does not
//!   accumulate; a smaller *angle random walk* does;
//! - periods come from a free-running timer (e.g. 10 MHz) with a slightly
//!   jittery turntable;
//! - optional defects: missed triggers (two revolutions in one row) and
//!   spikes.
//!
//! The scale factor is `K = K_n (1 + ΔSFC(t))` with Eq. (10):
//! `ΔSFC(t) = ΔSFC0 + ΔSFC1·t + ΔSFC2·e^(−αt)`, and with a [`ThermalSpec`]
//! the thermal terms `c_T·(T − T_ref) + c_Ṫ·dT/dt` of a block temperature
//! T that follows the ambient (with a laboratory's air-conditioning cycle)
//! and its own heating with time constant τ_T (first order, solved in
//! closed form), read by a sensor with noise and 0.01 °C quantisation.

use crate::ingest::{Run, RunForm, Temperatures};
use crate::units::{ARCSEC_PER_REV, EARTH_RATE_DEG_H};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal, Uniform};
use serde::{Deserialize, Serialize};

/// Everything that defines a simulated run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimulationSpec {
    pub revolutions: usize,
    /// Nominal revolution period (s).
    pub period_s: f64,
    /// Nominal scale factor K_n (pulse/arcsec).
    pub kn_pulse_per_arcsec: f64,
    /// Input rate seen by the gyro besides the turntable: earth rate
    /// component plus drift (deg/h).
    pub input_rate_deg_h: f64,
    /// Constant term ΔSFC0 (ppm).
    pub dsfc0_ppm: f64,
    /// Linear term ΔSFC1 (ppm/h).
    pub dsfc1_ppm_per_h: f64,
    /// Exponential amplitude ΔSFC2 (ppm).
    pub dsfc2_ppm: f64,
    /// Exponential rate α (1/s).
    pub alpha_per_s: f64,
    /// White angle noise at each trigger, RMS (arcsec).
    pub white_angle_noise_arcsec: f64,
    /// Angle random walk (deg/√h).
    pub arw_deg_per_sqrt_h: f64,
    /// Timer frequency of the period measurement (Hz); 0 for exact periods.
    pub timer_hz: f64,
    /// Relative RMS jitter of the turntable period.
    pub period_jitter_relative: f64,
    /// Rows (0-based revolution index) whose trigger is missed: the row holds
    /// this revolution and the next.
    pub missed_triggers: Vec<usize>,
    /// Spikes: (0-based revolution index, size in deg/h).
    pub spikes: Vec<(usize, f64)>,
    pub seed: u64,
    /// The block's temperature and its scale-factor terms; `None`: no
    /// temperature column, and the run is as without this field.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thermal: Option<ThermalSpec>,
}

/// The thermal model of a simulated run. The block temperature obeys
/// `τ_T·dT/dt = T_amb(t) + ΔT_self − T` with
/// `T_amb(t) = ambient + A·sin(2πt/P + φ)` and `T(0) = start`; its scale
/// factor has `c_T·(T − T_ref) + c_Ṫ·dT/dt` besides Eq. (10)'s terms.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ThermalSpec {
    /// Mean ambient temperature (°C).
    pub ambient_c: f64,
    /// Amplitude A of the ambient's cycle (°C); 0 for a steady ambient.
    pub ambient_cycle_c: f64,
    /// Period P of the ambient's cycle (s).
    pub ambient_cycle_period_s: f64,
    /// Phase φ of the cycle at t = 0 (rad).
    pub ambient_cycle_phase_rad: f64,
    /// Block temperature at power-on (°C).
    pub start_c: f64,
    /// Rise ΔT_self of the running block above ambient, when settled (°C).
    pub self_heating_c: f64,
    /// Thermal time constant τ_T (s).
    pub tau_t_s: f64,
    /// c_T (ppm/°C).
    pub c_t_ppm_per_c: f64,
    /// c_Ṫ (ppm·s/°C).
    pub c_tdot_ppm_s_per_c: f64,
    /// T_ref of c_T (°C).
    pub t_ref_c: f64,
    /// White noise of the sensor (°C RMS) before quantisation.
    pub sensor_noise_c: f64,
    /// Quantisation step of the sensor (°C); 0 for none.
    pub sensor_resolution_c: f64,
    /// A step of the ambient (°C) at [`ThermalSpec::ambient_step_at_s`]
    /// (a door opened, the air conditioning set anew); 0 for none.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub ambient_step_c: f64,
    /// When the ambient steps (s from power-on).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub ambient_step_at_s: f64,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// How a simulated run starts, for [`SimulationSpec::paper_like_thermal`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ThermalStart {
    /// Power-on at ambient temperature (22 °C).
    Cold,
    /// Power-on shortly after a run: the block is still 9 °C above ambient.
    Warm,
    /// A cold start in a room at 27 °C.
    OtherAmbient,
}

impl ThermalSpec {
    /// A block like the paper's gyro's: 12 °C of self-heating with
    /// τ_T = 2083 s (the paper's 1/α) in a 22 °C room whose air
    /// conditioning cycles by ±2 °C in 2 h; c_T and c_Ṫ such that a cold
    /// start gives the paper's ΔSFC2 = −0.0835 ppm (c_T − c_Ṫ/τ_T =
    /// 0.0835/12 ppm/°C); a 0.005 °C sensor with 0.01 °C steps.
    pub fn paper_like(start: ThermalStart) -> ThermalSpec {
        let tau_t_s = 2083.0;
        let c_tdot_ppm_s_per_c = 4.0;
        let (ambient_c, start_c, phase) = match start {
            ThermalStart::Cold => (22.0, 22.0, 0.0),
            ThermalStart::Warm => (22.0, 31.0, 1.0),
            ThermalStart::OtherAmbient => (27.0, 27.0, 2.5),
        };
        ThermalSpec {
            ambient_c,
            ambient_cycle_c: 2.0,
            ambient_cycle_period_s: 7200.0,
            ambient_cycle_phase_rad: phase,
            start_c,
            self_heating_c: 12.0,
            tau_t_s,
            c_t_ppm_per_c: 0.0835 / 12.0 + c_tdot_ppm_s_per_c / tau_t_s,
            c_tdot_ppm_s_per_c,
            t_ref_c: 25.0,
            sensor_noise_c: 0.005,
            sensor_resolution_c: 0.01,
            ambient_step_c: 0.0,
            ambient_step_at_s: 0.0,
        }
    }

    /// The block temperature T(t) (°C), dT/dt (°C/s) and ∫₀ᵗ(T − T_ref)ds
    /// (°C·s), in closed form: `T = E + g·sin(ωt + φ − ψ) + C·e^(−t/τ)`
    /// with E = ambient + ΔT_self, g = A/√(1 + ω²τ²), ψ = atan(ωτ), and
    /// for an ambient step S at t_s the response `S(1 − e^(−(t − t_s)/τ))`
    /// from t_s on.
    pub fn block(&self, t_s: f64) -> (f64, f64, f64) {
        let (temperature, rate, integral) = self.block_without_step(t_s);
        let since = t_s - self.ambient_step_at_s;
        if self.ambient_step_c == 0.0 || since <= 0.0 {
            return (temperature, rate, integral);
        }
        let (s, tau) = (self.ambient_step_c, self.tau_t_s);
        let rise = -(-since / tau).exp_m1();
        (
            temperature + s * rise,
            rate + s / tau * (-since / tau).exp(),
            integral + s * (since - tau * rise),
        )
    }

    fn block_without_step(&self, t_s: f64) -> (f64, f64, f64) {
        let tau = self.tau_t_s;
        let omega = if self.ambient_cycle_period_s > 0.0 {
            std::f64::consts::TAU / self.ambient_cycle_period_s
        } else {
            0.0
        };
        let equilibrium = self.ambient_c + self.self_heating_c;
        let g = self.ambient_cycle_c / (1.0 + (omega * tau).powi(2)).sqrt();
        let psi = (omega * tau).atan();
        let phase = self.ambient_cycle_phase_rad - psi;
        let c = self.start_c - equilibrium - g * phase.sin();
        let decay = (-t_s / tau).exp();
        let temperature = equilibrium + g * (omega * t_s + phase).sin() + c * decay;
        let rate = g * omega * (omega * t_s + phase).cos() - c / tau * decay;
        let cycle_integral = if omega > 0.0 {
            g / omega * (phase.cos() - (omega * t_s + phase).cos())
        } else {
            0.0
        };
        let integral =
            (equilibrium - self.t_ref_c) * t_s + cycle_integral + c * tau * -(-t_s / tau).exp_m1();
        (temperature, rate, integral)
    }

    /// ∫₀ᵗ of the thermal terms of ΔSFC (a fraction times s):
    /// `c_T ∫(T − T_ref) + c_Ṫ (T(t) − T(0))`.
    fn sfc_integral(&self, t_s: f64) -> f64 {
        let (temperature, _, integral) = self.block(t_s);
        1e-6 * (self.c_t_ppm_per_c * integral
            + self.c_tdot_ppm_s_per_c * (temperature - self.start_c))
    }
}

impl SimulationSpec {
    /// The white angle noise the simulated counts carry (arcsec RMS): σ_φ
    /// with the quantisation of the cumulative pulse counter, uniform over
    /// its step 1/K_n and independent from one trigger to the next, so it
    /// adds (1/K_n)²/12 to σ_φ² (0.4″ → 0.422″ for the paper-like run). The
    /// timer's quantisation of the periods enters Θ only through Ω_m·T_i
    /// (Eq. 6, Ω_m a few deg/h): about 1e-10″, left out. The Cramér–Rao
    /// bound of a simulated run uses this, not σ_φ alone.
    pub fn effective_white_angle_noise_arcsec(&self) -> f64 {
        let counter_step_arcsec = 1.0 / self.kn_pulse_per_arcsec;
        (self.white_angle_noise_arcsec.powi(2) + counter_step_arcsec.powi(2) / 12.0).sqrt()
    }

    /// A run like the paper's (Qin et al. 2007, Fig. 2 and Eq. 8): 19615
    /// revolutions in 29018 s, K_n = 2.1442501069, Ω_m ≈ 7.365 deg/h, noise
    /// ≈ 0.4 deg/h per revolution, and the scale-factor terms that Eq. (8)
    /// implies through Eq. (10) with Ω_r = 876 060 arcsec/s.
    pub fn paper_like(seed: u64) -> Self {
        let omega_r = ARCSEC_PER_REV * 19615.0 / 29018.0;
        SimulationSpec {
            revolutions: 19615,
            period_s: 29018.0 / 19615.0,
            kn_pulse_per_arcsec: 2.1442501069,
            input_rate_deg_h: 7.365,
            dsfc0_ppm: -0.0146,
            dsfc1_ppm_per_h: 2.0 * 6.3e-7 / omega_r * 3600.0 * 1e6,
            dsfc2_ppm: -4.8e-4 * 152.324 / omega_r * 1e6,
            alpha_per_s: 4.8e-4,
            white_angle_noise_arcsec: 0.4,
            arw_deg_per_sqrt_h: 0.002,
            timer_hz: 10e6,
            period_jitter_relative: 1e-5,
            missed_triggers: Vec::new(),
            spikes: Vec::new(),
            seed,
            thermal: None,
        }
    }

    /// [`Self::paper_like`] with its exponential made thermal: ΔSFC2 = 0
    /// and the block of [`ThermalSpec::paper_like`] (a temperature column).
    pub fn paper_like_thermal(seed: u64, start: ThermalStart) -> Self {
        SimulationSpec {
            dsfc2_ppm: 0.0,
            thermal: Some(ThermalSpec::paper_like(start)),
            ..Self::paper_like(seed)
        }
    }

    /// ΔSFC(t) as a fraction (not ppm).
    fn sfc_integral(&self, t_s: f64) -> f64 {
        // ∫₀ᵗ ΔSFC(s) ds
        let c0 = self.dsfc0_ppm * 1e-6;
        let c1 = self.dsfc1_ppm_per_h * 1e-6 / 3600.0;
        let c2 = self.dsfc2_ppm * 1e-6;
        let exp_part = if self.alpha_per_s > 0.0 {
            c2 * (-(-self.alpha_per_s * t_s).exp_m1()) / self.alpha_per_s
        } else {
            c2 * t_s
        };
        let thermal = self.thermal.as_ref().map_or(0.0, |th| th.sfc_integral(t_s));
        c0 * t_s + 0.5 * c1 * t_s * t_s + exp_part + thermal
    }
}

/// A simulated run as the acquisition would write it.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulatedRun {
    /// Measured end-of-revolution time stamps (s).
    pub time_s: Vec<f64>,
    /// Measured periods (s).
    pub period_s: Vec<f64>,
    /// Pulse counts (pulses).
    pub count: Vec<u64>,
    /// The temperature sensor's reading at each time stamp (°C), with a
    /// [`ThermalSpec`].
    pub temperature_c: Option<Vec<f64>>,
    pub spec: SimulationSpec,
}

/// Simulates a run.
pub fn simulate(spec: &SimulationSpec) -> SimulatedRun {
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let normal = StandardNormal;
    let kn = spec.kn_pulse_per_arcsec;
    let n = spec.revolutions;
    let arw_arcsec_per_sqrt_s = spec.arw_deg_per_sqrt_h * 60.0;
    let initial_phase_pulses: f64 = Uniform::new(0.0, 1.0).sample(&mut rng);

    let mut true_t = 0.0f64;
    let mut walk_arcsec = 0.0f64;
    let mut sfc_angle_arcsec = 0.0f64; // ∫ ΔSFC dΦ_turntable
    let mut previous_integral = 0.0f64;
    let jitter0: f64 = normal.sample(&mut rng);
    let phase0 = initial_phase_pulses + kn * spec.white_angle_noise_arcsec * jitter0;
    let mut previous_counter = phase0.floor();
    let mut previous_stamp = 0.0f64;
    let quantize = |t: f64| {
        if spec.timer_hz > 0.0 {
            (t * spec.timer_hz).floor() / spec.timer_hz
        } else {
            t
        }
    };

    let mut time_s = Vec::with_capacity(n);
    let mut period_s = Vec::with_capacity(n);
    let mut count = Vec::with_capacity(n);
    // The sensor's noise has a generator of its own: the counts are drawn
    // as without it.
    let mut sensor_rng = ChaCha8Rng::seed_from_u64(spec.seed ^ 0x7e3a_5c1d_9b2f_4e68);
    let mut temperature_c = spec.thermal.as_ref().map(|_| Vec::with_capacity(n));
    for k in 1..=n {
        let z: f64 = normal.sample(&mut rng);
        let true_period = spec.period_s * (1.0 + spec.period_jitter_relative * z);
        true_t += true_period;
        // The turntable turns 360° in this revolution: the scale-factor change
        // acts on the turntable angle, averaged over the revolution.
        let integral = spec.sfc_integral(true_t);
        sfc_angle_arcsec += ARCSEC_PER_REV * (integral - previous_integral) / true_period;
        previous_integral = integral;
        let w: f64 = normal.sample(&mut rng);
        walk_arcsec += arw_arcsec_per_sqrt_s * true_period.sqrt() * w;
        let white: f64 = normal.sample(&mut rng);
        let angle_arcsec = ARCSEC_PER_REV * k as f64
            + spec.input_rate_deg_h * true_t
            + sfc_angle_arcsec
            + walk_arcsec;
        let phase =
            initial_phase_pulses + kn * angle_arcsec + kn * spec.white_angle_noise_arcsec * white;
        let counter = phase.floor();
        let stamp = quantize(true_t);
        count.push((counter - previous_counter) as u64);
        period_s.push(stamp - previous_stamp);
        time_s.push(stamp);
        if let (Some(th), Some(out)) = (&spec.thermal, temperature_c.as_mut()) {
            let z: f64 = normal.sample(&mut sensor_rng);
            let reading = th.block(true_t).0 + th.sensor_noise_c * z;
            out.push(if th.sensor_resolution_c > 0.0 {
                (reading / th.sensor_resolution_c).round() * th.sensor_resolution_c
            } else {
                reading
            });
        }
        previous_counter = counter;
        previous_stamp = stamp;
    }
    for &(k, size_deg_h) in &spec.spikes {
        if k < n {
            let extra = (size_deg_h * kn * period_s[k]).round();
            count[k] = (count[k] as f64 + extra).max(0.0) as u64;
        }
    }
    let mut missed: Vec<usize> = spec
        .missed_triggers
        .iter()
        .copied()
        .filter(|&k| k + 1 < n)
        .collect();
    missed.sort_unstable();
    missed.dedup();
    for &k in missed.iter().rev() {
        count[k] += count[k + 1];
        period_s[k] += period_s[k + 1];
        time_s[k] = time_s[k + 1];
        count.remove(k + 1);
        period_s.remove(k + 1);
        time_s.remove(k + 1);
        if let Some(t) = temperature_c.as_mut() {
            t.remove(k);
        }
    }
    SimulatedRun {
        time_s,
        period_s,
        count,
        temperature_c,
        spec: spec.clone(),
    }
}

impl SimulatedRun {
    /// The run as the analysis reads it (count + period form).
    pub fn to_run(&self, name: &str) -> Run {
        Run {
            name: name.to_string(),
            form: RunForm::CountPeriod,
            period_s: self.period_s.clone(),
            count: Some(self.count.iter().map(|&c| c as f64).collect()),
            rate_deg_h: None,
            file_time_s: Some(self.time_s.clone()),
            line: (0..self.count.len() as u64).map(|k| k + 3).collect(),
            kn_from_file: Some(self.spec.kn_pulse_per_arcsec),
            latitude_from_file: None,
            comment_errors: Vec::new(),
            counts_negated: false,
            temperature: self.temperature_c.as_ref().map(|t| Temperatures {
                columns: vec!["temp_c".to_string()],
                values_c: vec![t.clone()],
            }),
            notes: Vec::new(),
        }
    }

    /// The run as a CSV file: a `# kn = …` comment, a header and one row per
    /// revolution (`time_s,period_s,count`, and `temp_c` with a thermal
    /// model).
    pub fn to_csv(&self) -> String {
        self.to_csv_signed(false)
    }

    /// [`SimulatedRun::to_csv`], the counts negative when `negative` (a
    /// counter-clockwise run).
    pub fn to_csv_signed(&self, negative: bool) -> String {
        let sign = if negative { "-" } else { "" };
        let mut out = String::with_capacity(self.count.len() * 40 + 256);
        let temperature = self.temperature_c.as_deref();
        out.push_str(&format!(
            "# rlg-sfc simulated run: {} revolutions, seed {}\n# kn = {}\ntime_s,period_s,count{}\n",
            self.count.len(),
            self.spec.seed,
            self.spec.kn_pulse_per_arcsec,
            if temperature.is_some() { ",temp_c" } else { "" }
        ));
        let decimals = match &self.spec.thermal {
            Some(th) if th.sensor_resolution_c >= 0.01 => 2,
            _ => 4,
        };
        for (k, ((t, p), c)) in self
            .time_s
            .iter()
            .zip(&self.period_s)
            .zip(&self.count)
            .enumerate()
        {
            match temperature {
                Some(temp) => out.push_str(&format!(
                    "{t:.7},{p:.7},{sign}{c},{:.*}\n",
                    decimals, temp[k]
                )),
                None => out.push_str(&format!("{t:.7},{p:.7},{sign}{c}\n")),
            }
        }
        out
    }
}

/// A simulated test campaign (docs/DESIGN.md §5): `gyros` gyros, each run
/// at every turntable rate, in both directions (or clockwise only), at
/// every soak temperature, `turn_ons` times each (a power cycle between
/// runs), with a known scale-factor model per run:
/// ΔK = offset_g + β·(r − r_mid) + c·x² + A·s/2 + τ·(T − T̄) + ε (ppm),
/// x = (r − r_mid)/half-span, s = ±1 (cw/ccw), ε ~ N(0, σ²) per run; it is
/// the run's ΔSFC0, with the time-varying terms of `base` on top.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CampaignSpec {
    pub gyros: usize,
    pub rates_deg_s: Vec<f64>,
    pub soaks_c: Vec<f64>,
    pub both_directions: bool,
    pub turn_ons: usize,
    /// Each run's duration (s): the number of revolutions follows the rate.
    pub duration_s: f64,
    pub latitude_deg: f64,
    /// The gyro's drift beside the Earth rate (deg/h).
    pub drift_deg_h: f64,
    /// c (ppm): the peak-to-peak residual from the least-squares line over the span.
    pub nonlinearity_ppm: f64,
    /// β (ppm per deg/s).
    pub rate_slope_ppm_per_deg_s: f64,
    /// A = K_cw − K_ccw (ppm).
    pub asymmetry_ppm: f64,
    /// τ (ppm/°C).
    pub temperature_coefficient_ppm_per_c: f64,
    /// σ of ε (ppm).
    pub between_run_sd_ppm: f64,
    /// Spread of the gyros' offsets (ppm).
    pub gyro_offset_sd_ppm: f64,
    /// Between-run spread of ΔSFC1 around `base.dsfc1_ppm_per_h` (ppm/h).
    pub dsfc1_between_run_sd_ppm_per_h: f64,
    /// Noise, K_n, the time-varying terms and timer of every run.
    pub base: SimulationSpec,
    pub seed: u64,
}

impl CampaignSpec {
    /// A typical acceptance campaign: 3 rates × 2 directions × 2 soaks × 2
    /// turn-ons = 24 runs of one hour per gyro, the paper's noise and
    /// time-varying terms, nonlinearity 2 ppm, asymmetry 1 ppm, 0.05 ppm/°C,
    /// run-to-run σ 0.5 ppm.
    pub fn typical(gyros: usize, seed: u64) -> CampaignSpec {
        CampaignSpec {
            gyros,
            rates_deg_s: vec![100.0, 250.0, 400.0],
            soaks_c: vec![20.0, 60.0],
            both_directions: true,
            turn_ons: 2,
            duration_s: 3600.0,
            latitude_deg: 28.2,
            drift_deg_h: 0.0,
            nonlinearity_ppm: 2.0,
            rate_slope_ppm_per_deg_s: 0.004,
            asymmetry_ppm: 1.0,
            temperature_coefficient_ppm_per_c: 0.05,
            between_run_sd_ppm: 0.5,
            gyro_offset_sd_ppm: 3.0,
            dsfc1_between_run_sd_ppm_per_h: 0.01,
            base: SimulationSpec::paper_like(seed),
            seed,
        }
    }

    /// A repeatability campaign: 8 turn-ons of one gyro at the paper's
    /// rate, clockwise, one soak, paper-like runs of 19615 revolutions
    /// (8 h), ΔSFC1 scattering 0.001 ppm/h between turn-ons (about its
    /// within-run standard error), σ 0.5 ppm.
    pub fn repeatability(seed: u64) -> CampaignSpec {
        let base = SimulationSpec::paper_like(seed);
        CampaignSpec {
            rates_deg_s: vec![360.0 / base.period_s],
            soaks_c: vec![20.0],
            both_directions: false,
            turn_ons: 8,
            duration_s: base.period_s * base.revolutions as f64,
            dsfc1_between_run_sd_ppm_per_h: 0.001,
            base,
            ..CampaignSpec::typical(1, seed)
        }
    }

    /// Runs per gyro.
    pub fn runs_per_gyro(&self) -> usize {
        self.rates_deg_s.len()
            * self.soaks_c.len().max(1)
            * if self.both_directions { 2 } else { 1 }
            * self.turn_ons
    }

    /// Revolutions of the whole campaign (every gyro's runs).
    pub fn total_revolutions(&self) -> f64 {
        let per_configuration: f64 = self
            .rates_deg_s
            .iter()
            .map(|&rate| (self.duration_s * rate / 360.0).round())
            .sum();
        per_configuration
            * (self.runs_per_gyro() / self.rates_deg_s.len().max(1)) as f64
            * self.gyros as f64
    }
}

/// One simulated campaign run: its file name and text, and its truth.
#[derive(Debug, Clone, PartialEq)]
pub struct CampaignRunTruth {
    pub name: String,
    pub serial: String,
    pub counter_clockwise: bool,
    pub rate_deg_s: f64,
    pub soak_c: f64,
    /// 1, 2, …: the gyro's power cycle.
    pub turn_on: usize,
    /// The run's ΔSFC0 (ppm): the scale-factor model's value for this run.
    pub dsfc0_ppm: f64,
    /// The run's ΔSFC1 (ppm/h).
    pub dsfc1_ppm_per_h: f64,
    /// The file as written: comment lines (`# serial`, `# direction`,
    /// `# rate_deg_s`, `# soak_c`, `# turn_on`, `# latitude`, `# kn`), a
    /// header and the rows; a counter-clockwise run's counts negative.
    pub csv: String,
}

/// Simulates every run of a campaign (gyro by gyro; within a gyro the
/// configurations in turn, each turn-on after the other).
pub fn simulate_campaign(spec: &CampaignSpec) -> Vec<CampaignRunTruth> {
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed ^ 0x5ca1_ab1e);
    let normal = StandardNormal;
    let (lo, hi) = spec
        .rates_deg_s
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &r| {
            (l.min(r), h.max(r))
        });
    let (mid, half) = (0.5 * (lo + hi), 0.5 * (hi - lo));
    let soaks = if spec.soaks_c.is_empty() {
        vec![20.0]
    } else {
        spec.soaks_c.clone()
    };
    let soak_mean = soaks.iter().sum::<f64>() / soaks.len() as f64;
    let directions: &[bool] = if spec.both_directions {
        &[false, true]
    } else {
        &[false]
    };
    let earth = EARTH_RATE_DEG_H * spec.latitude_deg.to_radians().sin();
    let mut out = Vec::new();
    let mut seed = spec.seed.wrapping_mul(1_000_003);
    for g in 0..spec.gyros {
        let serial = format!("SIM-{:03}", g + 1);
        let z: f64 = normal.sample(&mut rng);
        let offset = spec.gyro_offset_sd_ppm * z;
        for turn_on in 1..=spec.turn_ons {
            for &rate in &spec.rates_deg_s {
                for &ccw in directions {
                    for &soak in &soaks {
                        let x = if half > 0.0 { (rate - mid) / half } else { 0.0 };
                        let s = if ccw { -1.0 } else { 1.0 };
                        let e: f64 = normal.sample(&mut rng);
                        let e1: f64 = normal.sample(&mut rng);
                        let dsfc0 = offset
                            + spec.rate_slope_ppm_per_deg_s * (rate - mid)
                            + spec.nonlinearity_ppm * x * x
                            + 0.5 * spec.asymmetry_ppm * s
                            + spec.temperature_coefficient_ppm_per_c * (soak - soak_mean)
                            + spec.between_run_sd_ppm * e;
                        let dsfc1 =
                            spec.base.dsfc1_ppm_per_h + spec.dsfc1_between_run_sd_ppm_per_h * e1;
                        seed = seed.wrapping_add(1);
                        let period_s = 360.0 / rate;
                        let run_spec = SimulationSpec {
                            revolutions: (spec.duration_s / period_s).round() as usize,
                            period_s,
                            // Held as −N, a counter-clockwise run sees −(Ω_e + drift).
                            input_rate_deg_h: s * (earth + spec.drift_deg_h),
                            dsfc0_ppm: dsfc0,
                            dsfc1_ppm_per_h: dsfc1,
                            seed,
                            ..spec.base.clone()
                        };
                        let run = simulate(&run_spec);
                        let name = format!(
                            "{serial}_r{rate}_{}_t{soak}_on{turn_on}.csv",
                            if ccw { "ccw" } else { "cw" }
                        );
                        let header = format!(
                            "# serial = {serial}\n# direction = {}\n# rate_deg_s = {rate}\n# soak_c = {soak}\n# turn_on = {turn_on}\n# latitude = {}\n",
                            if ccw { "ccw" } else { "cw" },
                            spec.latitude_deg
                        );
                        out.push(CampaignRunTruth {
                            name,
                            serial: serial.clone(),
                            counter_clockwise: ccw,
                            rate_deg_s: rate,
                            soak_c: soak,
                            turn_on,
                            dsfc0_ppm: dsfc0,
                            dsfc1_ppm_per_h: dsfc1,
                            csv: header + &run.to_csv_signed(ccw),
                        });
                    }
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_are_near_nominal_and_reproducible() {
        let mut spec = SimulationSpec::paper_like(7);
        spec.revolutions = 500;
        let a = simulate(&spec);
        let b = simulate(&spec);
        assert_eq!(a, b);
        let nominal = spec.kn_pulse_per_arcsec * ARCSEC_PER_REV;
        for &c in &a.count {
            // 7.4 deg/h × 1.48 s ≈ 11″ ≈ 23 pulses above nominal, a few pulses of noise.
            assert!((c as f64 - nominal - 23.4).abs() < 10.0, "{c}");
        }
    }

    /// The increments d_k = (N_k/K_n − 1296000″) − Ω_m·T_k of Θ (Eq. 6) of
    /// a run with no scale-factor change, no random walk and no jitter are
    /// white angle noise alone: variance 2σ², lag-1 covariance −σ², with σ
    /// the effective noise; σ_φ alone (0.4″ against 0.422″) is 5% off.
    #[test]
    fn quantisation_adds_to_the_white_angle_noise_as_stated() {
        let mut spec = SimulationSpec::paper_like(11);
        spec.revolutions = 200_000;
        (spec.dsfc0_ppm, spec.dsfc1_ppm_per_h, spec.dsfc2_ppm) = (0.0, 0.0, 0.0);
        (spec.arw_deg_per_sqrt_h, spec.period_jitter_relative) = (0.0, 0.0);
        let run = simulate(&spec);
        let kn = spec.kn_pulse_per_arcsec;
        let gyro_angle_arcsec = |c: u64| c as f64 / kn - ARCSEC_PER_REV;
        let angle_arcsec: f64 = run.count.iter().map(|&c| gyro_angle_arcsec(c)).sum();
        let mean_rate_arcsec_s = angle_arcsec / run.period_s.iter().sum::<f64>();
        let d: Vec<f64> = run
            .count
            .iter()
            .zip(&run.period_s)
            .map(|(&c, &t)| gyro_angle_arcsec(c) - mean_rate_arcsec_s * t)
            .collect();
        let mean = d.iter().sum::<f64>() / d.len() as f64;
        let n = (d.len() - 1) as f64;
        let variance = d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
        let lag1 = d
            .windows(2)
            .map(|w| (w[0] - mean) * (w[1] - mean))
            .sum::<f64>()
            / n;
        let expected = spec.effective_white_angle_noise_arcsec();
        assert!((expected / 0.42205 - 1.0).abs() < 1e-4, "{expected}");
        for sigma in [(variance / 2.0).sqrt(), (-lag1).sqrt()] {
            assert!(
                (sigma / expected - 1.0).abs() < 0.01,
                "{sigma} against {expected}"
            );
        }
    }

    #[test]
    fn missed_trigger_merges_two_rows() {
        let mut spec = SimulationSpec::paper_like(3);
        spec.revolutions = 100;
        let clean = simulate(&spec);
        spec.missed_triggers = vec![40];
        let missed = simulate(&spec);
        assert_eq!(missed.count.len(), 99);
        assert_eq!(missed.count[40], clean.count[40] + clean.count[41]);
    }
}
