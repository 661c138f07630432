//! The rig's measurement and output stages, shared by every plant: the encoders, optional
//! measurement noise, and the DAC with its saturation.
//!
//! A law sees only what these stages let through ([`controller::Sample`]); the plants keep the
//! true state for traces.

use crate::params::{RigParams, dac_max_code};
use controller::{AXES, Axes};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// The output stage: clamp to ±range (always: the amplifier saturates), then, when enabled,
/// round to the nearest DAC code.
///
/// Codes run symmetrically over −(2^(bits−1) − 1) ..= 2^(bits−1) − 1, so 0 V and ±range are exact:
/// 8 bits over ±9 V gives 255 levels 70.87 mV apart. A non-finite command (NaN) outputs 0 V, as a
/// DAC that is handed garbage holds its zero code here.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dac {
    range_v: f64,
    lsb_v: f64,
    max_code: f64,
    quantise: bool,
}

impl Dac {
    /// The rig's DAC from its parameters; `quantise = false` keeps only the saturation.
    pub fn new(params: &RigParams, quantise: bool) -> Self {
        Dac {
            range_v: params.dac.range_v,
            lsb_v: params.dac_lsb_v(),
            max_code: dac_max_code(params.dac.bits),
            quantise,
        }
    }

    /// The DAC code for a command [V] (after clamping).
    pub fn code(&self, volts: f64) -> i32 {
        if !volts.is_finite() {
            return 0;
        }
        (volts / self.lsb_v)
            .round()
            .clamp(-self.max_code, self.max_code) as i32
    }

    /// The voltage [V] the stage actually applies for a command [V].
    pub fn apply(&self, volts: f64) -> f64 {
        if !volts.is_finite() {
            return 0.0;
        }
        if self.quantise {
            f64::from(self.code(volts)) * self.lsb_v
        } else {
            volts.clamp(-self.range_v, self.range_v)
        }
    }

    /// Both channels.
    pub fn apply_axes(&self, volts: &Axes) -> Axes {
        [self.apply(volts[0]), self.apply(volts[1])]
    }

    /// One code step [V].
    pub fn lsb_v(&self) -> f64 {
        self.lsb_v
    }

    /// The rail [V].
    pub fn range_v(&self) -> f64 {
        self.range_v
    }
}

/// An incremental encoder on a pinion shaft, read as a position along the pillar.
///
/// The count is the pinion's travel since boot divided by the resolution
/// ([`RigParams::metres_per_count`]: 2π·r/(ppr · counts per pulse)), rounded to the nearest count:
/// the encoder's zero is the static equilibrium and its phase there is half a count, so the
/// quantisation error is unbiased, uniform in ±½ count.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Encoder {
    metres_per_count: f64,
    quantise: bool,
}

impl Encoder {
    /// The encoder of one axis; `quantise = false` passes the position through unquantised.
    pub fn new(params: &RigParams, axis: usize, quantise: bool) -> Self {
        Encoder {
            metres_per_count: params.metres_per_count(axis),
            quantise,
        }
    }

    /// The count for a pinion travel [m] (rack-equivalent, from the boot position).
    pub fn count(&self, x_m: f64) -> i64 {
        if x_m.is_finite() {
            (x_m / self.metres_per_count).round() as i64
        } else {
            0
        }
    }

    /// The measured position [m] for a pinion travel [m].
    pub fn read(&self, x_m: f64) -> f64 {
        if self.quantise {
            self.count(x_m) as f64 * self.metres_per_count
        } else {
            x_m
        }
    }

    /// Resolution [m per count].
    pub fn metres_per_count(&self) -> f64 {
        self.metres_per_count
    }
}

/// Optional seeded Gaussian measurement noise [m], added to the pinion travel before the encoder
/// quantises it (vibration of the encoder mount, electrical jitter of the count edges).
#[derive(Clone, Debug)]
pub struct MeasurementNoise {
    std_m: f64,
    seed: u64,
    rng: ChaCha8Rng,
}

impl MeasurementNoise {
    /// Noise of standard deviation `std_m` [m] (0 = none), seeded.
    pub fn new(std_m: f64, seed: u64) -> Self {
        MeasurementNoise {
            std_m,
            seed,
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// Restarts the sequence from the seed.
    pub fn reset(&mut self) {
        self.rng = ChaCha8Rng::seed_from_u64(self.seed);
    }

    /// One noise value per axis [m].
    pub fn draw(&mut self) -> Axes {
        let mut n = [0.0; AXES];
        if self.std_m > 0.0 {
            for v in &mut n {
                let w: f64 = StandardNormal.sample(&mut self.rng);
                *v = self.std_m * w;
            }
        }
        n
    }
}

/// SplitMix64: derives independent sub-seeds (noise, each axis's disturbance) from one seed.
pub(crate) fn sub_seed(seed: u64, salt: u64) -> u64 {
    let mut z = seed ^ salt.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dac_is_8_bit_over_9_volts() {
        let p = RigParams::paper().unwrap();
        let d = Dac::new(&p, true);
        assert!((d.lsb_v() - 9.0 / 127.0).abs() < 1e-15);
        assert_eq!(d.apply(0.0), 0.0);
        assert_eq!(d.apply(9.0), 9.0);
        assert_eq!(d.apply(100.0), 9.0);
        assert_eq!(d.apply(-100.0), -9.0);
        assert_eq!(d.apply(f64::NAN), 0.0);
        assert_eq!(d.code(5.0), 71); // 5 / 0.070866 = 70.56 -> 71
        assert!((d.apply(5.0) - 71.0 * 9.0 / 127.0).abs() < 1e-12);
        // Every output is one of 255 levels.
        let mut levels: Vec<i32> = (-2000..=2000)
            .map(|i| d.code(f64::from(i) * 0.01))
            .collect();
        levels.dedup();
        assert_eq!(levels.len(), 255);
        let plain = Dac::new(&p, false);
        assert_eq!(plain.apply(5.0), 5.0);
        assert_eq!(plain.apply(12.0), 9.0);
    }

    #[test]
    fn encoder_counts_400_pulses_per_pinion_turn() {
        let p = RigParams::paper().unwrap();
        let turn_m = 2.0 * std::f64::consts::PI * p.motor1.pinion_radius_m;
        // Quadrature ×4: 1600 counts per turn of the pinion.
        let e = Encoder::new(&p, 0, true);
        assert_eq!(p.encoder.counts_per_pulse, 4);
        assert_eq!(e.count(turn_m), 1600);
        assert_eq!(e.count(-turn_m / 2.0), -800);
        let q = e.metres_per_count();
        assert!((q - 39.27e-6).abs() < 1e-8, "{q}");
        assert_eq!(e.read(0.49 * q), 0.0);
        assert_eq!(e.read(0.51 * q), q);
        let mut p1 = p.clone();
        p1.encoder.counts_per_pulse = 1;
        assert_eq!(Encoder::new(&p1, 1, true).count(turn_m), 400);
    }

    #[test]
    fn noise_is_seeded() {
        let mut a = MeasurementNoise::new(1e-4, 3);
        let mut b = MeasurementNoise::new(1e-4, 3);
        let va: Vec<Axes> = (0..10).map(|_| a.draw()).collect();
        let vb: Vec<Axes> = (0..10).map(|_| b.draw()).collect();
        assert_eq!(va, vb);
        a.reset();
        assert_eq!(a.draw(), va[0]);
        assert_eq!(MeasurementNoise::new(0.0, 1).draw(), [0.0, 0.0]);
        assert_ne!(sub_seed(1, 1), sub_seed(1, 2));
    }
}
