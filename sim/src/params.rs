//! Every physical constant of the rig, with its unit and its source (docs/design.md §12).
//!
//! # The model these parameters feed
//!
//! Positions are pillar heights [m] of the centre of each mass, positive up. With the masses'
//! heights h₁, h₂, the spring lengths are `ℓ₁ = y₁ − h₁/2` (ground to M1's underside) and
//! `ℓ₂ = (y₂ − h₂/2) − (y₁ + h₁/2)` (M1's top to M2's underside). Both springs are compression
//! springs that carry the weight of what sits on them.
//!
//! In deviations x from the static equilibrium, and with the nonlinearities off, every plant of this
//! crate integrates the paper's eq. (1), written with physical constants:
//!
//! ```text
//! M₁ ẍ₁ = −(K₁+K₂) x₁ + K₂ x₂ − (B₁ + B₂ + c₁) ẋ₁ + B₂ ẋ₂ + F₁ + d₁
//! M₂ ẍ₂ =  K₂ x₁ − K₂ x₂ + B₂ ẋ₁ − (B₂ + c₂) ẋ₂ + F₂ + d₂
//! F_i  = N_i τ_i / r_i,   τ_i = Kt_i · i_i,   L_i di_i/dt = V_i − R_i i_i − Ke_i N_i ẋ_i / r_i
//! ```
//!
//! With no inductance the motor is a force source with a back-EMF damper:
//! `F_i = g_i V_i − c_i ẋ_i`, force constant `g_i = Kt N/(R r)` [N/V] and back-EMF damping
//! `c_i = Kt Ke N²/(R r²) = g_i² R` [N·s/m]. The motors sit on the external frame, so their
//! back-EMF damps each mass against the ground. With c₂ = 0 this is exactly eq. (1) with
//! Ω_i = M_i and 1/(εΩ_i) = g_i/M_i; the paper lumps the motor constants into β, ε.
//!
//! M_i is the whole moving mass of stage i as the spring sees it: the carriage, the eccentric
//! wheel, and the reflected rotor inertia J N²/r² of its motor. Gravity acts on the *true* mass
//! M_i − J N²/r² only ([`RigParams::true_mass_kg`]).
//!
//! # The back-EMF constraint (docs/design.md §12), resolved
//!
//! Table 1's diagonal poles pin the total damping each mass sees: ≈ 63.6 N·s/m on M1 (12.7 s⁻¹ ·
//! 5 kg) and ≈ 7.6 N·s/m on M2. A voltage-driven motor of force constant g adds g²R of damping,
//! and that damping cannot exceed M2's 7.6 N·s/m. The paper preset keeps g = 4 N/V, which leaves
//! ±9 V enough authority to track 15 mm sines at 0.5 Hz (6.0 V) and 2 Hz (4.2 V) with margin for
//! the controller's own corrections, and therefore takes a low-resistance motor,
//! R = 0.40 Ω (c = 6.4 N·s/m). The rest of the damping is mechanical: B₂ = 1.2 N·s/m between the
//! masses and B₁ = 56 N·s/m on M1's guide, so that M1 sees 56 + 6.4 + 1.2 = 63.6 N·s/m and M2
//! sees 1.2 + 6.4 = 7.6 N·s/m, the totals of docs/design.md §12. The alternative, a smaller g with
//! a more common winding resistance, fails the tracking experiment: g = 2 N/V with R = 1.6 Ω gives
//! 18 N at 9 V, below the 24 N that M1 needs at 0.5 Hz, and only 1 N above the 17 N at 2 Hz.
//! The price of R = 0.40 Ω is current: 22.5 A at 9 V stall, a power-amplifier stage.

use controller::AXES;
use controller::toml_pos::error_line_col;
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::path::Path;

/// Errors of loading, overriding and validating rig parameters. Each names the file or the
/// field, and the rule.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum ParamError {
    /// The file could not be read: its path and the OS's error.
    #[error(transparent)]
    Io(#[from] controller::FileError),
    /// A rig file named in a scenario or on the command line is in none of the places looked
    /// at, or is not a built-in.
    #[error("{file}: {why}")]
    NotFound {
        /// The name as written (shortened when very long).
        file: String,
        /// `not found; tried A (beside the scenario), then B (…)`, or the built-ins.
        why: String,
    },
    /// The text is not valid TOML for rig parameters (syntax, an unknown key, a wrong type).
    #[error("{file}:{line}:{column}: {message}")]
    Parse {
        /// The file's path (or `<override>`).
        file: String,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What was expected.
        message: String,
    },
    /// An override names a key that rig parameters do not have, or gives it a wrong type.
    #[error("rig override `{key}`: {message}")]
    Override {
        /// The dotted key path, e.g. `k1.stiffness_n_per_m`.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// A field breaks a rule.
    #[error("rig parameter `{field}` = {value}: {rule}")]
    Invalid {
        /// The dotted field path, e.g. `m1.mass_kg`.
        field: String,
        /// Its value.
        value: f64,
        /// The rule it breaks.
        rule: String,
    },
}

/// One moving stage: a carriage on the guide pillar.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MassParams {
    /// Total moving mass [kg] as the springs see it: carriage, eccentric wheel and the reflected
    /// rotor inertia J·N²/r² of the stage's motor. Source: calibration (docs/design.md §12:
    /// M1 = 5.0 kg, M2 = 1.0 kg).
    pub mass_kg: f64,
    /// Height of the carriage along the pillar [m]; sets the spring lengths and the no-overlap
    /// rules. Source: our geometry.
    pub height_m: f64,
    /// Lower end stop: the lowest pillar height [m] of the carriage's centre. Source: our geometry.
    pub end_stop_lower_m: f64,
    /// Upper end stop: the highest pillar height [m] of the carriage's centre. Source: our geometry.
    pub end_stop_upper_m: f64,
    /// Coulomb friction force of the guide [N], used only when the friction nonlinearity is on.
    /// Source: our choice (the paper mentions the guide but gives no value).
    pub coulomb_friction_n: f64,
}

/// A coil spring. Its force is `K·δ` in extension δ (negative in compression), plus the optional
/// nonlinearity (spring hardening and buckling, switched on as one nonlinearity).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpringParams {
    /// Spring rate K [N/m]. Source: calibration (docs/design.md §12: K1 = 1.64 kN/m,
    /// K2 = 2.09 kN/m).
    pub stiffness_n_per_m: f64,
    /// Free length [m]. Source: our geometry.
    pub rest_length_m: f64,
    /// Cubic hardening K₃ [N/m³]: the force gains `K₃·δ³`. Nonlinearity only. Source: our choice
    /// (the paper names the spring's nonlinearity but gives no figure).
    pub hardening_n_per_m3: f64,
    /// Compression [m] beyond which the unguided spring buckles sideways and its rate drops to
    /// `buckled_stiffness_ratio·K` ("the buckling deformation of the unguided spring", paper §2).
    /// 0 = never buckles. Nonlinearity only. Source: our choice.
    pub buckling_compression_m: f64,
    /// Rate after buckling, as a fraction of K, in (0, 1]. Nonlinearity only.
    pub buckled_stiffness_ratio: f64,
}

/// A DC servo motor driving its stage's rack through a gearbox and a pinion.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotorParams {
    /// Winding (terminal) resistance R [Ω]. Source: calibration, see the module docs (the
    /// back-EMF constraint).
    pub resistance_ohm: f64,
    /// Torque constant Kt [N·m/A], equal in SI units to the back-EMF constant Ke [V·s/rad].
    /// Source: calibration (force constant Kt·N/(R·r) = 4 N/V, docs/design.md §12).
    pub torque_constant_n_m_per_a: f64,
    /// Rotor inertia J [kg·m²]; reflected onto the rack as J·N²/r², part of the stage's mass.
    /// Source: our choice (a small servo motor).
    pub rotor_inertia_kg_m2: f64,
    /// Gear ratio N between the motor and the pinion (motor turns per pinion turn). Source: our
    /// choice.
    pub gear_ratio: f64,
    /// Pinion pitch radius r [m] (module 1, 20 teeth: 10 mm). The encoder sits on this shaft.
    /// Source: our choice.
    pub pinion_radius_m: f64,
    /// Armature inductance L [H]; 0 ignores it (the current follows the voltage at once). Source:
    /// our choice; the paper's eq. (1) has no electrical state.
    pub inductance_h: f64,
    /// Total backlash of the gear train, as rack travel [m]. Nonlinearity only. Source: our choice.
    pub backlash_m: f64,
    /// Tooth-contact stiffness of the mesh when the backlash is taken up [N/m]. Nonlinearity only.
    pub mesh_stiffness_n_per_m: f64,
    /// Tooth-contact damping of the mesh when in contact [N·s/m]. Nonlinearity only.
    pub mesh_damping_n_s_per_m: f64,
}

/// The eccentric-mass wheel on a stage, the paper's disturbance source.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WheelParams {
    /// Eccentric mass m [kg], part of the stage's mass. 0 = no wheel. Source: our choice.
    pub eccentric_mass_kg: f64,
    /// Eccentricity e [m]: the distance of the eccentric mass from the wheel's axle. Source: our
    /// choice. At ω the wheel shakes its stage with a force of amplitude m·e·ω².
    pub eccentric_radius_m: f64,
    /// Inertia of the wheel disc about its own centre of mass [kg·m²] (the eccentric's own m·e²
    /// comes on top). Source: our choice.
    pub disc_inertia_kg_m2: f64,
    /// Torque limit of the wheel's drive [N·m]; must exceed m·g·e to lift the eccentric over the
    /// top. It sets the spin-up time. Source: our choice.
    pub motor_max_torque_n_m: f64,
    /// Speed [Hz] (turns per second) the wheel runs at when switched on without a speed. Source:
    /// our choice (the paper gives "constant speed", no figure).
    pub speed_hz: f64,
}

/// The incremental encoder on each pinion shaft.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EncoderParams {
    /// Pulses (lines) per revolution of the pinion shaft. Source: the paper ("400 pulses per
    /// revolution").
    pub pulses_per_rev: u32,
    /// Counts per pulse: 1 counts one edge per pulse, 4 decodes quadrature (×4). Allowed: 1, 2, 4.
    ///
    /// The paper gives "400 pulses per revolution", the line count of the encoder's A/B channels.
    /// The preset decodes them ×4 (1600 counts per pinion turn, 39.3 µm per count), as the
    /// quadrature decoder chips of encoder interface cards do. The choice is measured, not just
    /// conventional: identified the paper's way, ×1 counting (157 µm per count) biases
    /// equation-error least squares so much that M1's decay rate comes out at 11.3 s⁻¹ against
    /// Table 1's 6.4 s⁻¹ (+77 %), so the paper's own rig cannot have been read at ×1 and still
    /// produced Table 1; ×4 gives +5 % (`tests/calibration.rs`).
    pub counts_per_pulse: u32,
}

/// The output stage: a bipolar DAC and its amplifier.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DacParams {
    /// Resolution [bits]. Source: the paper (8-bit interface cards).
    pub bits: u32,
    /// Output range ±range [V]; commands beyond it saturate. Source: the paper (±9 V).
    pub range_v: f64,
}

/// Every physical constant of the rig. Read it from TOML ([`RigParams::from_toml_file`]), apply a
/// scenario's overrides ([`RigParams::with_overrides`]); every constructor validates.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigParams {
    /// Preset name.
    #[serde(default)]
    pub name: String,
    /// What the preset is.
    #[serde(default)]
    pub description: String,
    /// Gravitational acceleration [m/s²], acting down the pillar. Source: standard (9.81).
    pub gravity_m_per_s2: f64,
    /// B1 [N·s/m]: viscous damping of M1 against the ground (its guide), per eq. (1). Motor 1's
    /// back-EMF comes on top. Source: calibration (module docs).
    pub b1_n_s_per_m: f64,
    /// B2 [N·s/m]: viscous damping between M1 and M2, per eq. (1). Motor 2's back-EMF comes on
    /// top, against the ground. Source: calibration (module docs).
    pub b2_n_s_per_m: f64,
    /// The main mass M1.
    pub m1: MassParams,
    /// The secondary mass M2.
    pub m2: MassParams,
    /// Spring K1, ground to M1.
    pub k1: SpringParams,
    /// Spring K2, M1 to M2.
    pub k2: SpringParams,
    /// Motor 1, driving M1.
    pub motor1: MotorParams,
    /// Motor 2, driving M2.
    pub motor2: MotorParams,
    /// Eccentric wheel on M1.
    pub wheel1: WheelParams,
    /// Eccentric wheel on M2.
    pub wheel2: WheelParams,
    /// Encoders (the same on both pinions).
    pub encoder: EncoderParams,
    /// Output stage (the same on both motors).
    pub dac: DacParams,
}

/// The paper preset, `assets/rigs/paper.toml`, compiled in.
pub const PAPER_TOML: &str = include_str!("../../assets/rigs/paper.toml");

/// Largest wheel speed we accept [Hz]; beyond it a physics substep of 1/400 s would turn the
/// wheel by more than a quarter turn at one substep.
pub const MAX_WHEEL_SPEED_HZ: f64 = 100.0;

/// Continuous-time linear model of eq. (1) with these parameters: `ż = A z + B_u V + B_d d`.
///
/// States: `[x₁, ẋ₁, x₂, ẋ₂]` [m, m/s] (deviations from the static equilibrium), then, with a
/// nonzero inductance on either motor, `[i₁, i₂]` [A]. Inputs: motor voltages V [V] and
/// disturbance forces d [N] on each mass.
#[derive(Clone, Debug, PartialEq)]
pub struct LinearModel {
    /// System matrix A (4×4 or 6×6).
    pub a: DMatrix<f64>,
    /// Voltage input matrix B_u (n×2).
    pub b_u: DMatrix<f64>,
    /// Disturbance-force input matrix B_d (n×2).
    pub b_d: DMatrix<f64>,
}

impl RigParams {
    /// The paper preset (docs/design.md §12), from the compiled-in `assets/rigs/paper.toml`.
    pub fn paper() -> Result<Self, ParamError> {
        Self::from_toml_str(PAPER_TOML, "assets/rigs/paper.toml")
    }

    /// Reads and validates a rig file. Errors name the file, and the line and column or field.
    pub fn from_toml_file(path: &Path) -> Result<Self, ParamError> {
        let file = path.display().to_string();
        let text = controller::file_error::read_to_string(path)?;
        Self::from_toml_str(&text, &file)
    }

    /// Parses and validates rig parameters from TOML; `file` names the source in errors.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Self, ParamError> {
        let p: RigParams = toml::from_str(text).map_err(|e| {
            let (line, column) = error_line_col(text, &e);
            ParamError::Parse {
                file: file.to_string(),
                line,
                column,
                message: e.message().trim().to_string(),
            }
        })?;
        p.validate()?;
        Ok(p)
    }

    /// The parameters as TOML text that [`RigParams::from_toml_str`] reads back.
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// A copy with a scenario's `[rig]` overrides merged in, then validated.
    ///
    /// Keys merge recursively (`k1 = { stiffness_n_per_m = 1500.0 }` changes one field of K1).
    /// An unknown key or a wrong type is an error naming the dotted key; integers are accepted for
    /// real-valued fields.
    pub fn with_overrides(&self, overrides: &toml::Table) -> Result<RigParams, ParamError> {
        let mut base = toml::Table::try_from(self).map_err(|e| ParamError::Override {
            key: String::new(),
            message: format!("cannot represent the base parameters: {e}"),
        })?;
        let pristine = base.clone();
        merge(&mut base, overrides, "")?;
        let p: RigParams = match toml::Value::Table(base).try_into() {
            Ok(p) => p,
            Err(e) => {
                let e: toml::de::Error = e;
                // Name the key: retry one override leaf at a time.
                let key = leaves(overrides, "")
                    .into_iter()
                    .find(|(_, single)| {
                        let mut b = pristine.clone();
                        merge(&mut b, single, "").is_ok()
                            && toml::Value::Table(b).try_into::<RigParams>().is_err()
                    })
                    .map(|(k, _)| k)
                    .unwrap_or_default();
                return Err(ParamError::Override {
                    key,
                    message: e.message().trim().to_string(),
                });
            }
        };
        p.validate()?;
        Ok(p)
    }

    /// The stage parameters of axis 0 (M1) or 1 (M2).
    pub fn mass(&self, axis: usize) -> &MassParams {
        if axis == 0 { &self.m1 } else { &self.m2 }
    }

    /// The motor of axis 0 (M1) or 1 (M2).
    pub fn motor(&self, axis: usize) -> &MotorParams {
        if axis == 0 {
            &self.motor1
        } else {
            &self.motor2
        }
    }

    /// The wheel of axis 0 (M1) or 1 (M2).
    pub fn wheel(&self, axis: usize) -> &WheelParams {
        if axis == 0 {
            &self.wheel1
        } else {
            &self.wheel2
        }
    }

    /// Motor force constant g = Kt·N/(R·r) [N/V]: the rack force per volt at standstill.
    pub fn force_constant_n_per_v(&self, axis: usize) -> f64 {
        let m = self.motor(axis);
        m.torque_constant_n_m_per_a * m.gear_ratio / (m.resistance_ohm * m.pinion_radius_m)
    }

    /// Back-EMF damping c = Kt·Ke·N²/(R·r²) = g²·R [N·s/m] of a voltage-driven motor, against the
    /// ground.
    pub fn back_emf_damping_n_s_per_m(&self, axis: usize) -> f64 {
        let m = self.motor(axis);
        let kn_r = m.torque_constant_n_m_per_a * m.gear_ratio / m.pinion_radius_m;
        kn_r * kn_r / m.resistance_ohm
    }

    /// Motor current per unit rack force, r/(Kt·N) [A/N]; its inverse Kt·N/r [N/A] turns current
    /// into rack force.
    pub fn rack_force_per_amp_n_per_a(&self, axis: usize) -> f64 {
        let m = self.motor(axis);
        m.torque_constant_n_m_per_a * m.gear_ratio / m.pinion_radius_m
    }

    /// Reflected rotor inertia J·N²/r² [kg], part of [`MassParams::mass_kg`].
    pub fn reflected_mass_kg(&self, axis: usize) -> f64 {
        let m = self.motor(axis);
        m.rotor_inertia_kg_m2 * (m.gear_ratio / m.pinion_radius_m).powi(2)
    }

    /// The mass gravity acts on [kg]: M − J·N²/r² (the rotor's inertia is reflected, its weight
    /// is carried by the frame).
    pub fn true_mass_kg(&self, axis: usize) -> f64 {
        self.mass(axis).mass_kg - self.reflected_mass_kg(axis)
    }

    /// Total damping M_i sees in eq. (1) [N·s/m]: B1 + B2 + c₁ on M1, B2 + c₂ on M2.
    pub fn total_damping_n_s_per_m(&self, axis: usize) -> f64 {
        let c = self.back_emf_damping_n_s_per_m(axis);
        if axis == 0 {
            self.b1_n_s_per_m + self.b2_n_s_per_m + c
        } else {
            self.b2_n_s_per_m + c
        }
    }

    /// Encoder resolution on axis i [m per count]: 2π·r / (ppr · counts per pulse).
    pub fn metres_per_count(&self, axis: usize) -> f64 {
        2.0 * PI * self.motor(axis).pinion_radius_m
            / (f64::from(self.encoder.pulses_per_rev) * f64::from(self.encoder.counts_per_pulse))
    }

    /// DAC step [V]: range / (2^(bits−1) − 1). The DAC uses the symmetric codes
    /// −(2^(bits−1) − 1) ..= 2^(bits−1) − 1, so 0 V and both rails are exact (an 8-bit
    /// offset-binary converter's extra code −128 is left unused).
    pub fn dac_lsb_v(&self) -> f64 {
        self.dac.range_v / dac_max_code(self.dac.bits)
    }

    /// Spring lengths [m] for pillar heights `y` of the two mass centres: (ℓ₁, ℓ₂).
    pub fn spring_lengths_m(&self, y: [f64; AXES]) -> [f64; AXES] {
        [
            y[0] - 0.5 * self.m1.height_m,
            (y[1] - 0.5 * self.m2.height_m) - (y[0] + 0.5 * self.m1.height_m),
        ]
    }

    /// The static equilibrium under gravity with linear springs: pillar heights [m] of the mass
    /// centres. K1 carries both true weights, K2 carries M2's:
    /// `ℓ₁ = L₁ − (m₁+m₂)g/K₁`, `ℓ₂ = L₂ − m₂g/K₂`.
    pub fn equilibrium_m(&self) -> [f64; AXES] {
        let g = self.gravity_m_per_s2;
        let (m1, m2) = (self.true_mass_kg(0), self.true_mass_kg(1));
        let l1 = self.k1.rest_length_m - (m1 + m2) * g / self.k1.stiffness_n_per_m;
        let l2 = self.k2.rest_length_m - m2 * g / self.k2.stiffness_n_per_m;
        let y1 = l1 + 0.5 * self.m1.height_m;
        let y2 = y1 + 0.5 * self.m1.height_m + l2 + 0.5 * self.m2.height_m;
        [y1, y2]
    }

    /// The continuous-time linear model of eq. (1) (module docs), with an electrical state per
    /// motor when either inductance is nonzero.
    pub fn linear_model(&self) -> LinearModel {
        let with_current = self.motor1.inductance_h > 0.0 || self.motor2.inductance_h > 0.0;
        let n = if with_current { 6 } else { 4 };
        let mut a = DMatrix::zeros(n, n);
        let mut b_u = DMatrix::zeros(n, 2);
        let mut b_d = DMatrix::zeros(n, 2);
        let (k1, k2) = (self.k1.stiffness_n_per_m, self.k2.stiffness_n_per_m);
        let (b1, b2) = (self.b1_n_s_per_m, self.b2_n_s_per_m);
        let (m1, m2) = (self.m1.mass_kg, self.m2.mass_kg);
        a[(0, 1)] = 1.0;
        a[(2, 3)] = 1.0;
        a[(1, 0)] = -(k1 + k2) / m1;
        a[(1, 1)] = -(b1 + b2) / m1;
        a[(1, 2)] = k2 / m1;
        a[(1, 3)] = b2 / m1;
        a[(3, 0)] = k2 / m2;
        a[(3, 1)] = b2 / m2;
        a[(3, 2)] = -k2 / m2;
        a[(3, 3)] = -b2 / m2;
        b_d[(1, 0)] = 1.0 / m1;
        b_d[(3, 1)] = 1.0 / m2;
        for axis in 0..AXES {
            let vel = 2 * axis + 1;
            let m = self.mass(axis).mass_kg;
            let mot = self.motor(axis);
            if with_current {
                // L di/dt = V − R i − (Ke N / r) v ; F = (Kt N / r) i.
                let ir = 4 + axis;
                let kf = self.rack_force_per_amp_n_per_a(axis);
                if mot.inductance_h > 0.0 {
                    let l = mot.inductance_h;
                    a[(ir, ir)] = -mot.resistance_ohm / l;
                    a[(ir, vel)] = -kf / l;
                    b_u[(ir, axis)] = 1.0 / l;
                    a[(vel, ir)] = kf / m;
                } else {
                    // This motor has no inductance: its current state is unused (held at 0,
                    // decoupled) and it acts as a force source with back-EMF damping.
                    a[(ir, ir)] = -1.0;
                    a[(vel, vel)] -= self.back_emf_damping_n_s_per_m(axis) / m;
                    b_u[(vel, axis)] = self.force_constant_n_per_v(axis) / m;
                }
            } else {
                a[(vel, vel)] -= self.back_emf_damping_n_s_per_m(axis) / m;
                b_u[(vel, axis)] = self.force_constant_n_per_v(axis) / m;
            }
        }
        LinearModel { a, b_u, b_d }
    }

    /// Checks every rule; the error names the first field that breaks one.
    pub fn validate(&self) -> Result<(), ParamError> {
        let g = self.gravity_m_per_s2;
        nonneg("gravity_m_per_s2", g)?;
        nonneg("b1_n_s_per_m", self.b1_n_s_per_m)?;
        nonneg("b2_n_s_per_m", self.b2_n_s_per_m)?;
        for (s, sp) in [("k1", &self.k1), ("k2", &self.k2)] {
            positive(&format!("{s}.stiffness_n_per_m"), sp.stiffness_n_per_m)?;
            positive(&format!("{s}.rest_length_m"), sp.rest_length_m)?;
            nonneg(&format!("{s}.hardening_n_per_m3"), sp.hardening_n_per_m3)?;
            nonneg(
                &format!("{s}.buckling_compression_m"),
                sp.buckling_compression_m,
            )?;
            let r = sp.buckled_stiffness_ratio;
            if !(r.is_finite() && r > 0.0 && r <= 1.0) {
                return invalid(
                    &format!("{s}.buckled_stiffness_ratio"),
                    r,
                    "must be in (0, 1]",
                );
            }
        }
        for axis in 0..AXES {
            let n = axis + 1;
            let mot = self.motor(axis);
            positive(&format!("motor{n}.resistance_ohm"), mot.resistance_ohm)?;
            positive(
                &format!("motor{n}.torque_constant_n_m_per_a"),
                mot.torque_constant_n_m_per_a,
            )?;
            nonneg(
                &format!("motor{n}.rotor_inertia_kg_m2"),
                mot.rotor_inertia_kg_m2,
            )?;
            positive(&format!("motor{n}.gear_ratio"), mot.gear_ratio)?;
            positive(&format!("motor{n}.pinion_radius_m"), mot.pinion_radius_m)?;
            nonneg(&format!("motor{n}.inductance_h"), mot.inductance_h)?;
            nonneg(&format!("motor{n}.backlash_m"), mot.backlash_m)?;
            positive(
                &format!("motor{n}.mesh_stiffness_n_per_m"),
                mot.mesh_stiffness_n_per_m,
            )?;
            nonneg(
                &format!("motor{n}.mesh_damping_n_s_per_m"),
                mot.mesh_damping_n_s_per_m,
            )?;
            let w = self.wheel(axis);
            nonneg(&format!("wheel{n}.eccentric_mass_kg"), w.eccentric_mass_kg)?;
            nonneg(
                &format!("wheel{n}.eccentric_radius_m"),
                w.eccentric_radius_m,
            )?;
            positive(
                &format!("wheel{n}.disc_inertia_kg_m2"),
                w.disc_inertia_kg_m2,
            )?;
            positive(
                &format!("wheel{n}.motor_max_torque_n_m"),
                w.motor_max_torque_n_m,
            )?;
            let lift = w.eccentric_mass_kg * g * w.eccentric_radius_m;
            if w.motor_max_torque_n_m <= lift {
                return invalid(
                    &format!("wheel{n}.motor_max_torque_n_m"),
                    w.motor_max_torque_n_m,
                    &format!(
                        "must exceed m·g·e = {lift:.4} N·m to lift the eccentric over the top"
                    ),
                );
            }
            let s = w.speed_hz;
            if !(s.is_finite() && (0.0..=MAX_WHEEL_SPEED_HZ).contains(&s)) {
                return invalid(
                    &format!("wheel{n}.speed_hz"),
                    s,
                    &format!("must be in [0, {MAX_WHEEL_SPEED_HZ}] Hz"),
                );
            }
            let mp = self.mass(axis);
            let f = format!("m{n}.mass_kg");
            positive(&f, mp.mass_kg)?;
            let carried = self.reflected_mass_kg(axis) + w.eccentric_mass_kg;
            if mp.mass_kg <= carried {
                return invalid(
                    &f,
                    mp.mass_kg,
                    &format!(
                        "must exceed the reflected rotor inertia J·N²/r² plus the eccentric mass \
                         ({carried:.4} kg): the carriage itself needs a positive mass"
                    ),
                );
            }
            positive(&format!("m{n}.height_m"), mp.height_m)?;
            nonneg(&format!("m{n}.coulomb_friction_n"), mp.coulomb_friction_n)?;
            finite(&format!("m{n}.end_stop_lower_m"), mp.end_stop_lower_m)?;
            finite(&format!("m{n}.end_stop_upper_m"), mp.end_stop_upper_m)?;
            if mp.end_stop_upper_m <= mp.end_stop_lower_m {
                return invalid(
                    &format!("m{n}.end_stop_upper_m"),
                    mp.end_stop_upper_m,
                    &format!(
                        "must be above m{n}.end_stop_lower_m = {}",
                        mp.end_stop_lower_m
                    ),
                );
            }
        }
        if self.encoder.pulses_per_rev == 0 {
            return invalid("encoder.pulses_per_rev", 0.0, "must be at least 1");
        }
        let cpp = self.encoder.counts_per_pulse;
        if !matches!(cpp, 1 | 2 | 4) {
            return invalid(
                "encoder.counts_per_pulse",
                f64::from(cpp),
                "must be 1 (one edge per pulse), 2 or 4 (quadrature ×4)",
            );
        }
        if !(2..=24).contains(&self.dac.bits) {
            return invalid("dac.bits", f64::from(self.dac.bits), "must be in 2..=24");
        }
        positive("dac.range_v", self.dac.range_v)?;

        // Geometry. First the rest state under gravity: the rest lengths must leave the masses
        // apart and above the ground.
        let eq = self.equilibrium_m();
        let len = self.spring_lengths_m(eq);
        if len[0] <= 0.0 {
            return invalid(
                "k1.rest_length_m",
                self.k1.rest_length_m,
                &format!(
                    "puts M1 through the ground: under gravity K1 would be {:.4} m long",
                    len[0]
                ),
            );
        }
        if len[1] <= 0.0 {
            return invalid(
                "k2.rest_length_m",
                self.k2.rest_length_m,
                &format!(
                    "puts the masses through each other: under gravity K2 would be {:.4} m long",
                    len[1]
                ),
            );
        }
        // Then the end stops: they must hold the rest state, and no travel between them may put
        // M1 into the ground or the masses into each other.
        for axis in 0..AXES {
            let mp = self.mass(axis);
            let n = axis + 1;
            if !(mp.end_stop_lower_m < eq[axis] && eq[axis] < mp.end_stop_upper_m) {
                return invalid(
                    &format!("m{n}.end_stop_lower_m"),
                    mp.end_stop_lower_m,
                    &format!(
                        "the end stops [{}, {}] m must contain the static equilibrium {:.4} m",
                        mp.end_stop_lower_m, mp.end_stop_upper_m, eq[axis]
                    ),
                );
            }
        }
        if self.m1.end_stop_lower_m - 0.5 * self.m1.height_m <= 0.0 {
            return invalid(
                "m1.end_stop_lower_m",
                self.m1.end_stop_lower_m,
                "lets M1 reach the ground (lower stop minus half its height must be above 0)",
            );
        }
        let top1 = self.m1.end_stop_upper_m + 0.5 * self.m1.height_m;
        let bottom2 = self.m2.end_stop_lower_m - 0.5 * self.m2.height_m;
        if bottom2 <= top1 {
            return invalid(
                "m2.end_stop_lower_m",
                self.m2.end_stop_lower_m,
                &format!(
                    "lets the masses pass through each other: M2's underside at its lower stop \
                     ({bottom2:.4} m) must be above M1's top at its upper stop ({top1:.4} m)"
                ),
            );
        }
        Ok(())
    }
}

/// Largest DAC code magnitude, 2^(bits−1) − 1.
pub fn dac_max_code(bits: u32) -> f64 {
    f64::from((1u32 << (bits.clamp(2, 24) - 1)) - 1)
}

fn invalid(field: &str, value: f64, rule: &str) -> Result<(), ParamError> {
    Err(ParamError::Invalid {
        field: field.to_string(),
        value,
        rule: rule.to_string(),
    })
}

fn finite(field: &str, v: f64) -> Result<(), ParamError> {
    if v.is_finite() {
        Ok(())
    } else {
        invalid(field, v, "must be finite")
    }
}

fn positive(field: &str, v: f64) -> Result<(), ParamError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        invalid(field, v, "must be positive")
    }
}

fn nonneg(field: &str, v: f64) -> Result<(), ParamError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        invalid(field, v, "must be zero or positive")
    }
}

/// Every leaf of `over` as (dotted key, a table holding only that leaf).
fn leaves(over: &toml::Table, prefix: &str) -> Vec<(String, toml::Table)> {
    let mut out = Vec::new();
    for (key, value) in over {
        let path = if prefix.is_empty() {
            key.clone()
        } else {
            format!("{prefix}.{key}")
        };
        match value {
            toml::Value::Table(t) => {
                for (p, inner) in leaves(t, &path) {
                    let mut wrapped = toml::Table::new();
                    wrapped.insert(key.clone(), toml::Value::Table(inner));
                    out.push((p, wrapped));
                }
            }
            v => {
                let mut single = toml::Table::new();
                single.insert(key.clone(), v.clone());
                out.push((path, single));
            }
        }
    }
    out
}

/// Merges `over` into `base`: tables recursively, values replaced. Every key must exist in `base`
/// with a compatible type.
fn merge(base: &mut toml::Table, over: &toml::Table, prefix: &str) -> Result<(), ParamError> {
    for (key, value) in over {
        let path = if prefix.is_empty() {
            key.clone()
        } else {
            format!("{prefix}.{key}")
        };
        let Some(slot) = base.get_mut(key) else {
            let known: Vec<&str> = base.keys().map(String::as_str).collect();
            return Err(ParamError::Override {
                key: path,
                message: format!("unknown key; expected one of: {}", known.join(", ")),
            });
        };
        match (slot, value) {
            (toml::Value::Table(b), toml::Value::Table(o)) => merge(b, o, &path)?,
            (toml::Value::Table(_), other) => {
                return Err(ParamError::Override {
                    key: path,
                    message: format!("expected a table, got {}", other.type_str()),
                });
            }
            (slot @ toml::Value::Float(_), toml::Value::Integer(i)) => {
                *slot = toml::Value::Float(*i as f64);
            }
            (slot, v) if slot.same_type(v) => *slot = v.clone(),
            (slot, v) => {
                return Err(ParamError::Override {
                    key: path,
                    message: format!("expected {}, got {}", slot.type_str(), v.type_str()),
                });
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> RigParams {
        RigParams::paper().expect("the paper preset is valid")
    }

    #[test]
    fn paper_preset_has_the_calibrated_constants() {
        let p = paper();
        assert_eq!(p.m1.mass_kg, 5.0);
        assert_eq!(p.m2.mass_kg, 1.0);
        assert_eq!(p.k1.stiffness_n_per_m, 1640.0);
        assert_eq!(p.k2.stiffness_n_per_m, 2090.0);
        for axis in 0..2 {
            assert!((p.force_constant_n_per_v(axis) - 4.0).abs() < 1e-12);
            // Back-EMF damping g²R.
            let g = p.force_constant_n_per_v(axis);
            let want = g * g * p.motor(axis).resistance_ohm;
            assert!((p.back_emf_damping_n_s_per_m(axis) - want).abs() < 1e-12);
        }
        // docs/design.md §12 totals: 56 + 7.6 on M1, 7.6 on M2.
        assert!((p.total_damping_n_s_per_m(0) - 63.6).abs() < 1e-9);
        assert!((p.total_damping_n_s_per_m(1) - 7.6).abs() < 1e-9);
        assert_eq!(p.encoder.pulses_per_rev, 400);
        assert_eq!(p.dac.bits, 8);
        assert_eq!(p.dac.range_v, 9.0);
    }

    #[test]
    fn toml_round_trip() {
        let p = paper();
        let back = RigParams::from_toml_str(&p.to_toml_string(), "round").unwrap();
        assert_eq!(p, back);
    }

    #[test]
    fn overrides_merge_and_validate() {
        let p = paper();
        let t: toml::Table =
            toml::from_str("b1_n_s_per_m = 0\n[k1]\nstiffness_n_per_m = 1500\n").unwrap();
        let q = p.with_overrides(&t).unwrap();
        assert_eq!(q.k1.stiffness_n_per_m, 1500.0);
        assert_eq!(q.b1_n_s_per_m, 0.0);
        assert_eq!(q.k1.rest_length_m, p.k1.rest_length_m);

        let t: toml::Table = toml::from_str("[k1]\nstifness_n_per_m = 1500.0\n").unwrap();
        let e = p.with_overrides(&t).unwrap_err().to_string();
        assert!(
            e.contains("k1.stifness_n_per_m") && e.contains("unknown key"),
            "{e}"
        );
        assert!(e.contains("stiffness_n_per_m"), "lists the known keys: {e}");

        let t: toml::Table = toml::from_str("[m1]\nmass_kg = \"heavy\"\n").unwrap();
        let e = p.with_overrides(&t).unwrap_err().to_string();
        assert!(
            e.contains("m1.mass_kg") && e.contains("expected float"),
            "{e}"
        );

        let t: toml::Table = toml::from_str("[encoder]\npulses_per_rev = -4\n").unwrap();
        let e = p.with_overrides(&t).unwrap_err().to_string();
        assert!(
            e.contains("`encoder.pulses_per_rev`") && e.contains("u32"),
            "{e}"
        );

        let t: toml::Table = toml::from_str("[m1]\nmass_kg = -1.0\n").unwrap();
        let e = p.with_overrides(&t).unwrap_err();
        match e {
            ParamError::Invalid { field, rule, .. } => {
                assert_eq!(field, "m1.mass_kg");
                assert!(rule.contains("positive"), "{rule}");
            }
            other => panic!("{other}"),
        }
    }

    #[test]
    fn invalid_values_name_field_and_rule() {
        let p = paper();
        let bad = |f: &dyn Fn(&mut RigParams)| {
            let mut q = p.clone();
            f(&mut q);
            match q.validate() {
                Err(ParamError::Invalid { field, rule, .. }) => (field, rule),
                other => panic!("expected an invalid field, got {other:?}"),
            }
        };
        let (f, r) = bad(&|q| q.m2.mass_kg = -0.5);
        assert_eq!(f, "m2.mass_kg");
        assert!(r.contains("positive"));
        let (f, r) = bad(&|q| q.encoder.pulses_per_rev = 0);
        assert_eq!(f, "encoder.pulses_per_rev");
        assert!(r.contains("at least 1"));
        let (f, r) = bad(&|q| q.k2.rest_length_m = 0.001);
        assert_eq!(f, "k2.rest_length_m");
        assert!(r.contains("through each other"), "{r}");
        let (f, r) = bad(&|q| q.m2.end_stop_lower_m = q.m1.end_stop_upper_m);
        assert_eq!(f, "m2.end_stop_lower_m");
        assert!(
            r.contains("pass through each other") || r.contains("equilibrium"),
            "{r}"
        );
        let (f, _) = bad(&|q| q.m1.mass_kg = 0.25);
        assert_eq!(f, "m1.mass_kg");
        let (f, _) = bad(&|q| q.encoder.counts_per_pulse = 3);
        assert_eq!(f, "encoder.counts_per_pulse");
        let (f, _) = bad(&|q| q.wheel1.motor_max_torque_n_m = 1e-4);
        assert_eq!(f, "wheel1.motor_max_torque_n_m");
        let (f, _) = bad(&|q| q.motor1.resistance_ohm = f64::NAN);
        assert_eq!(f, "motor1.resistance_ohm");
        let (f, r) = bad(&|q| q.k2.buckled_stiffness_ratio = 0.0);
        assert_eq!(f, "k2.buckled_stiffness_ratio");
        assert!(r.contains("(0, 1]"));
    }

    #[test]
    fn parse_errors_name_file_line_and_column() {
        let text = PAPER_TOML.replace("pulses_per_rev = 400", "pulses_per_rev = -4");
        let e = RigParams::from_toml_str(&text, "rigs/bad.toml").unwrap_err();
        match &e {
            ParamError::Parse { file, line, .. } => {
                assert_eq!(file, "rigs/bad.toml");
                let want = PAPER_TOML
                    .lines()
                    .position(|l| l.starts_with("pulses_per_rev"))
                    .unwrap()
                    + 1;
                assert_eq!(*line, want, "{e}");
            }
            other => panic!("{other}"),
        }
        let text = format!("{PAPER_TOML}\n[colour]\nred = 1\n");
        let e = RigParams::from_toml_str(&text, "rigs/bad.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("rigs/bad.toml:") && e.contains("colour"),
            "{e}"
        );
        let e = RigParams::from_toml_file(Path::new("/nonexistent/rig.toml")).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/rig.toml"));
    }

    #[test]
    fn equilibrium_balances_true_weights() {
        let p = paper();
        let eq = p.equilibrium_m();
        let l = p.spring_lengths_m(eq);
        let g = p.gravity_m_per_s2;
        let f1 = p.k1.stiffness_n_per_m * (p.k1.rest_length_m - l[0]);
        let f2 = p.k2.stiffness_n_per_m * (p.k2.rest_length_m - l[1]);
        assert!((f2 - p.true_mass_kg(1) * g).abs() < 1e-9);
        assert!((f1 - f2 - p.true_mass_kg(0) * g).abs() < 1e-9);
        assert!(p.true_mass_kg(0) < p.m1.mass_kg);
    }

    #[test]
    fn linear_model_is_eq1() {
        let p = paper();
        let m = p.linear_model();
        assert_eq!(m.a.nrows(), 4);
        let a = &m.a;
        let total1 = p.total_damping_n_s_per_m(0);
        assert!((a[(1, 0)] + (1640.0 + 2090.0) / 5.0).abs() < 1e-12);
        assert!((a[(1, 1)] + total1 / 5.0).abs() < 1e-12);
        assert!((a[(3, 2)] + 2090.0).abs() < 1e-12);
        assert!((a[(3, 3)] + 7.6).abs() < 1e-9);
        assert!((m.b_u[(1, 0)] - 4.0 / 5.0).abs() < 1e-12);
        assert!((m.b_u[(3, 1)] - 4.0).abs() < 1e-12);
        let mut q = p.clone();
        q.motor2.inductance_h = 1e-3;
        let m6 = q.linear_model();
        assert_eq!(m6.a.nrows(), 6);
        // DC: the electrical state settles to i = V/R, so the DC gain is unchanged.
        let dc4 = -(m.a.clone().try_inverse().unwrap() * &m.b_u);
        let dc6 = -(m6.a.clone().try_inverse().unwrap() * &m6.b_u);
        for r in [0usize, 2] {
            for c in 0..2 {
                assert!((dc4[(r, c)] - dc6[(r, c)]).abs() < 1e-12);
            }
        }
    }
}
