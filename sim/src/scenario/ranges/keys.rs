//! The table itself: every scenario and model key with its interval, usual band, unit and
//! reason, as data ([`super::KeyRange`] rows; `..E` leaves a field at "not checked"). The
//! checker and the Markdown writer in the parent module read it; nothing here runs.

use super::Bound::{Dac, Duration, Num, Rail, Soft, Travel, TravelMm};
use super::{DAY_S, KeyRange, NYQUIST_HZ, closed, closed_open, open, open_closed};
use controller::io::{AXES, RATE_HZ, TICK_S};
use std::f64::consts::PI;

pub(super) const E: KeyRange = KeyRange {
    key: "",
    kinds: &[],
    unit: "–",
    range: None,
    usual: None,
    max_chars: None,
    values: "",
    reason: "",
    usual_reason: "",
};

const PATH_CHARS: usize = 4096;
const WAVES: &[&str] = &["sine", "square", "chirp", "prbs", "multisine"];
const ST: &[&str] = &["self_tuning"];
const RST: &[&str] = &["fixed_rst", "self_tuning"];
const OFFSETS: &[&str] = &["sine", "square", "step"];

/// The reason of every frequency key: the sampling theorem.
const BELOW_NYQUIST: &str = "below the 200 Hz Nyquist frequency of the 400 Hz loop";
/// Why a reference above 20 Hz is unusual.
const CANNOT_FOLLOW: &str =
    "above 20 Hz, three times the rig's highest mode, the masses cannot follow";

/// Every key of a scenario file, with its range, unit and reason.
pub static SCENARIO_KEYS: &[KeyRange] = &[
    KeyRange {
        key: "name",
        max_chars: Some(100),
        values: "1 to 100 characters, no `/`, `\\` or control characters",
        reason: "it names the output directory",
        ..E
    },
    KeyRange {
        key: "description",
        max_chars: Some(10_000),
        values: "at most 10 000 characters",
        reason: "a description is read by people: longer text belongs in a document",
        ..E
    },
    KeyRange {
        key: "duration_s",
        unit: "s",
        range: open_closed(Num(0.0), Num(DAY_S)),
        reason: "a run holds duration/T + 1 ticks in memory and on disk: a day is 34.6 million",
        ..E
    },
    KeyRange {
        key: "seed",
        values: "a whole number in [0, 2⁶³)",
        reason: "any seed is as good as any other (TOML integers are 64-bit signed)",
        ..E
    },
    // [plant]
    KeyRange {
        key: "plant.kind",
        values: "`rapier`, `linear` or `arx`",
        reason: "the three plants of sim",
        ..E
    },
    KeyRange {
        key: "plant.substeps",
        unit: "steps per tick",
        range: closed(Num(1.0), Num(1000.0)),
        usual: closed(Num(1.0), Num(50.0)),
        reason: "at least one physics step per tick; 1000 (2.5 µs steps) is far below any time \
                 constant of the rig and costs 1000 times the run time",
        usual_reason: "beyond 50 steps (50 µs) the rapier scene no longer changes, only its cost",
        ..E
    },
    KeyRange {
        key: "plant.seed",
        values: "a whole number in [0, 2⁶³)",
        reason: "replaced by the scenario's `seed`",
        ..E
    },
    KeyRange {
        key: "plant.arx_model",
        max_chars: Some(PATH_CHARS),
        values: "`builtin:table1`, `builtin:paper-rig` or a path (at most 4096 characters) to a model \
                 file, relative to the scenario; see the model keys",
        reason: "kind = \"arx\" only",
        ..E
    },
    KeyRange {
        key: "plant.nonlinearities.*",
        values: "true or false (`spring`, `friction`, `backlash`)",
        reason: "kind = \"rapier\" only",
        ..E
    },
    KeyRange {
        key: "plant.sensors.noise_std_m",
        unit: "m",
        range: closed(Num(0.0), Travel(1.0)),
        usual: closed(Num(0.0), Num(0.001)),
        reason: "noise larger than the travel to the end stops (75 mm on the paper rig) measures \
                 nothing",
        usual_reason: "1 mm of noise is 25 encoder counts (0.039 mm each): a rig this noisy is \
                       broken",
        ..E
    },
    KeyRange {
        key: "plant.sensors.encoder",
        values: "true or false",
        ..E
    },
    KeyRange {
        key: "plant.sensors.dac",
        values: "true or false",
        ..E
    },
    KeyRange {
        key: "plant.disturbance.*.kind",
        values: "`off`, `wheel`, `random_wheel` or `random_force`",
        ..E
    },
    KeyRange {
        key: "plant.disturbance.*.speed_hz",
        unit: "Hz",
        range: closed(Num(0.0), Num(100.0)),
        usual: closed(Num(0.0), Num(20.0)),
        reason: "beyond 100 Hz a physics substep turns the wheel by more than a quarter turn",
        usual_reason: "above 20 Hz the eccentric's force m·e·ω² exceeds 60 N on the paper rig, \
                       more than the motors' 36 N (4 N/V × 9 V) can cancel",
        ..E
    },
    KeyRange {
        key: "plant.disturbance.*.mean_hz",
        unit: "Hz",
        range: closed(Num(0.0), Num(100.0)),
        usual: closed(Num(0.0), Num(20.0)),
        reason: "as `speed_hz`; mean ± spread must stay in [0, 100] Hz too",
        usual_reason: "as `speed_hz`",
        ..E
    },
    KeyRange {
        key: "plant.disturbance.*.spread_hz",
        unit: "Hz",
        range: closed(Num(0.0), Num(100.0)),
        reason: "as `speed_hz`; mean ± spread must stay in [0, 100] Hz too",
        ..E
    },
    KeyRange {
        key: "plant.disturbance.*.hold_s",
        unit: "s",
        range: closed(Num(TICK_S), Num(DAY_S)),
        reason: "the speed changes at most once a tick (2.5 ms)",
        ..E
    },
    KeyRange {
        key: "plant.disturbance.*.std_dev_n",
        unit: "N",
        range: closed(Num(0.0), Num(1000.0)),
        usual: closed(Num(0.0), Num(36.0)),
        reason: "1 kN on a 1 to 5 kg mass is 20 to 100 g: no shaker of this rig",
        usual_reason: "above 36 N, the motors' largest force (4 N/V × 9 V on the paper rig), no \
                       law can cancel the disturbance",
        ..E
    },
    KeyRange {
        key: "plant.disturbance.*.cutoff_hz",
        unit: "Hz",
        range: open(Num(0.0), Num(NYQUIST_HZ)),
        reason: BELOW_NYQUIST,
        ..E
    },
    // [rig]
    KeyRange {
        key: "rig.preset",
        max_chars: Some(PATH_CHARS),
        values: "`paper`, a name under assets/rigs/ or a path (at most 4096 characters)",
        ..E
    },
    KeyRange {
        key: "rig.overrides",
        values: "keys of the rig file",
        reason: "checked by the rig file's own rules (sim/src/params.rs, `RigParams::validate`)",
        ..E
    },
    // [law]
    KeyRange {
        key: "law.kind",
        values: "`none`, `open_loop`, `pid`, `fixed_rst` or `self_tuning`",
        ..E
    },
    KeyRange {
        key: "law.u_max_v",
        unit: "V",
        range: open_closed(Num(0.0), Dac(1.0)),
        reason: "the DAC saturates at its range (±9 V on the paper rig): a law that thinks its rail \
                 is higher is clipped without knowing it, and its anti-windup and saturation flags \
                 are wrong",
        ..E
    },
    KeyRange {
        key: "law.model",
        max_chars: Some(PATH_CHARS),
        values: "`builtin:table1`, `builtin:paper-rig` or a path (at most 4096 characters) to a model \
                 file",
        reason: "the model must be sampled at 400 Hz and have 2 outputs (see the model keys)",
        ..E
    },
    KeyRange {
        key: "law.zeta",
        kinds: RST,
        range: open_closed(Num(0.0), Num(10.0)),
        usual: closed(Num(0.1), Num(2.0)),
        reason: "ζ > 0 keeps the desired poles inside the unit circle; beyond 10 one of them sits \
                 at z ≈ 1 and the loop stops responding",
        usual_reason: "ζ < 0.1 rings for tens of periods, ζ > 2 is slower than the open loop",
        ..E
    },
    KeyRange {
        key: "law.wn_rad_per_s",
        kinds: RST,
        unit: "rad/s",
        range: open(Num(0.0), Num(PI * RATE_HZ)),
        usual: closed(Num(1.0), Num(2.0 * PI * 100.0)),
        reason: "ωn·T must stay below π (ωn < 1256.6 rad/s at 400 Hz): beyond, the desired \
                 poles alias",
        usual_reason: "above 628 rad/s (100 Hz, a quarter of the sample rate) the design asks \
                       for more than a 2.5 ms tick and a two-sample delay can give; below 1 rad/s \
                       it is slower than the rig's own modes (4.4 and 7.3 Hz)",
        ..E
    },
    KeyRange {
        key: "law.d",
        kinds: RST,
        unit: "samples",
        range: closed(Num(1.0), Num(16.0)),
        usual: closed(Num(1.0), Num(4.0)),
        reason: "at least the model's own sample; 16 (40 ms) is longer than any delay of the rig",
        usual_reason: "the rig's delay is 2 samples (the command of tick k is applied from k + 1)",
        ..E
    },
    KeyRange {
        key: "law.conditioning",
        kinds: RST,
        values: "true or false",
        ..E
    },
    KeyRange {
        key: "law.aux_pole",
        kinds: ST,
        range: closed_open(Num(0.0), Num(1.0)),
        usual: closed(Num(0.0), Num(0.9)),
        reason: "two auxiliary poles per axis at z = aux_pole (docs/adaptation-over-hours.md): \
                 inside the unit circle, 0 is the paper's design (no auxiliary poles)",
        usual_reason: "above 0.9 the auxiliary poles are slower than 42 rad/s and dominate the \
                       designed ωn = 200 rad/s",
        ..E
    },
    KeyRange {
        key: "law.redesign_threshold",
        kinds: ST,
        range: closed(Num(0.0), Num(1e6)),
        usual: closed(Num(0.0), Num(4.0)),
        reason: "κ in units of each parameter's tick-to-tick step RMS (docs/performance.md): 0 \
                 redesigns whenever θ changes (the paper's law)",
        usual_reason: "above 4 the applied controller trails the estimate by many steps",
        ..E
    },
    KeyRange {
        key: "law.roll_off",
        kinds: ST,
        values: "true or false",
        ..E
    },
    KeyRange {
        key: "law.supervisor.modulus_margin_min",
        kinds: ST,
        range: closed(Num(0.0), Num(1.0)),
        usual: closed(Num(0.1), Num(0.5)),
        reason: "the supervisor applies a redesign only while its modulus margin \
                 ΔM = 1/max σ_max(S) on the estimate is at least this; the sensitivity peaks at 1 \
                 or above (Bode's integral), so ΔM ≤ 1; 0 turns the check off \
                 (docs/adaptation-over-hours.md)",
        usual_reason: "the paper-rig model's designs have ΔM ≈ 0.42–0.49; Landau & Zito's usual \
                       target is 0.5, and below 0.1 the check catches only a loop at the edge \
                       of instability",
        ..E
    },
    KeyRange {
        key: "law.supervisor.max_r_root",
        kinds: ST,
        range: open_closed(Num(0.0), Num(1e6)),
        usual: closed(Num(0.9), Num(1.0)),
        reason: "the largest |z| of det R's roots a redesign may have: positive; large values turn \
                 the check off",
        usual_reason: "the paper-rig model's designs have roots up to 0.64–0.68; above 1 the \
                       controller itself is unstable (Table 1's own design has 1.95)",
        ..E
    },
    KeyRange {
        key: "law.supervisor.every_ticks",
        kinds: ST,
        unit: "ticks",
        range: closed(Num(1.0), Num(4e6)),
        usual: closed(Num(1.0), Num(400.0)),
        reason: "the fewest ticks between two of the supervisor's verdicts (default 40 = 0.1 s): \
                 at least one",
        usual_reason: "a redesign waits up to this long before it is applied: above 1 s the law \
                       adapts late",
        ..E
    },
    KeyRange {
        key: "law.supervisor.grid_points",
        kinds: ST,
        range: closed(Num(2.0), Num(10000.0)),
        usual: closed(Num(20.0), Num(100.0)),
        reason: "points of the supervisor's log grid from 0.1 Hz to Nyquist (default 31): at \
                 least the two ends",
        usual_reason: "31 points find the fine grid's ΔM within 1 % on the paper-rig model; more \
                       cost time every verdict",
        ..E
    },
    KeyRange {
        key: "law.supervisor.prediction_error_ratio_max",
        kinds: ST,
        range: open_closed(Num(1.0), Num(1e6)),
        usual: closed(Num(2.0), Num(10.0)),
        reason: "the prediction-error criterion (absent: off): the loop is degraded when an \
                 output's windowed RMS a-priori prediction error exceeds this ratio times its \
                 reference (the RMS when the applied controller was accepted, at least the floor); \
                 a ratio of 1 or less would trip on the reference itself",
        usual_reason: "2 trips on paper-03's burst at its onset and stays quiet in paper-04 \
                       and -05 (window RMS ≤ 0.035 mm, bound ≥ 0.1 mm); the window RMS varies by \
                       ±15 % from window to window, so below 2 little margin is left; above 10 \
                       only a loop far gone trips it",
        ..E
    },
    KeyRange {
        key: "law.supervisor.prediction_error_floor_mm",
        kinds: ST,
        unit: "mm",
        range: open_closed(Num(0.0), TravelMm(1.0)),
        usual: closed(Num(0.02), Num(1.0)),
        reason: "the floor of the prediction error's reference RMS (default 0.05 mm): positive, \
                 so that a reference taken at rest (e ≈ 0) does not trip on encoder flicker; at \
                 most the travel to the end stops",
        usual_reason: "the paper scenarios' window RMS is 0.02–0.035 mm (one count's \
                       quantisation, 39 µm/√12, through the model): a floor below it trips on \
                       counts, above 1 mm the criterion sees only millimetre errors",
        ..E
    },
    KeyRange {
        key: "law.supervisor.prediction_error_window_ticks",
        kinds: ST,
        unit: "ticks",
        range: closed(Num(1.0), Num(4e6)),
        usual: closed(Num(40.0), Num(4000.0)),
        reason: "the window of the prediction error's RMS (default 400 = 1 s): at least one tick",
        usual_reason: "below 0.1 s a single quantisation spike dominates the RMS; above 10 s a \
                       slow degradation is seen late (a burst trips early either way)",
        ..E
    },
    KeyRange {
        key: "law.supervisor.prediction_error_fallback",
        kinds: ST,
        values: "`initial` (θ(0)'s controller, estimators restarted; default) or `last_good` \
                 (the controller of the last healthy window)",
        ..E
    },
    KeyRange {
        key: "law.state_limit",
        kinds: ST,
        unit: "mm",
        range: open_closed(Num(0.0), Num(1e12)),
        usual: closed(TravelMm(1.0), Num(1e9)),
        reason: "a positive bound; 10¹² mm keeps the RST arithmetic far from overflow",
        usual_reason: "a bound below the travel to the end stops (75 mm) clips states the rig \
                       really takes",
        ..E
    },
    KeyRange {
        key: "law.condition_limit",
        kinds: ST,
        range: open_closed(Num(1.0), Num(1e16)),
        reason: "a condition number is at least 1; beyond 10¹⁶ (1/ε of f64) the solve of eq. (25) \
                 has no correct digit",
        ..E
    },
    KeyRange {
        key: "law.estimator.kind",
        kinds: &["rls_forgetting", "constant_trace_dead_zone"],
        values: "`rls_forgetting` or `constant_trace_dead_zone`",
        ..E
    },
    KeyRange {
        key: "law.estimator.lambda",
        range: open_closed(Num(0.0), Num(1.0)),
        usual: closed(Num(0.95), Num(1.0)),
        reason: "a forgetting factor: λ = 1 forgets nothing, λ ≤ 0 is no weighting",
        usual_reason: "below 0.95 the memory 1/(1 − λ) is under 20 ticks (50 ms), a fraction of \
                       the slowest mode's 230 ms period: the estimate follows the noise",
        ..E
    },
    KeyRange {
        key: "law.estimator.p0",
        unit: "model units",
        range: open_closed(Num(0.0), Num(1e6)),
        usual: closed(Num(1e-6), Num(100.0)),
        reason: "P(0) = p0·I is θ's prior covariance: positive; beyond 10⁶ the first update's \
                 ΨᵀPΨ (Ψ in mm and V) swamps the 1 of the normaliser and P overflows within a few \
                 updates",
        usual_reason: "θ's entries are of order 1 (a's) and 0.01 (b's in mm/V): a prior standard \
                       deviation √p0 above 10 is no prior, below 0.001 freezes θ(0)",
        ..E
    },
    KeyRange {
        key: "law.estimator.c1",
        unit: "model units",
        range: open_closed(Num(0.0), Num(1e6)),
        usual: closed(Num(1e-8), Num(100.0)),
        reason: "C1 is the trace P is normalised to after every update (eq. 9): positive, and \
                 bounded like p0",
        usual_reason: "as p0: the trace is shared by 8 parameters of order 1 and 0.01",
        ..E
    },
    KeyRange {
        key: "law.estimator.c2",
        unit: "model units",
        range: closed(Num(0.0), Num(1e6)),
        usual: closed(Num(0.0), Num(1.0)),
        reason: "a floor added to P's diagonal (eq. 9): zero or positive, bounded like p0",
        usual_reason: "a floor above 1 is larger than any meaningful trace C1",
        ..E
    },
    KeyRange {
        key: "law.estimator.a_bar",
        range: open_closed(Num(0.0), Num(1.0)),
        reason: "ā is the update gain outside the dead zone (eq. 10): a fraction of the full step",
        ..E
    },
    KeyRange {
        key: "law.estimator.delta",
        unit: "mm (model output unit)",
        range: closed(Num(0.0), TravelMm(0.5)),
        usual: closed(Num(0.0), Num(1.0)),
        reason: "the estimator is frozen while |e| ≤ 2δ: with 2δ beyond the travel to the end \
                 stops (75 mm) it never updates",
        usual_reason: "a dead zone 2δ above 2 mm hides errors of a seventh of the paper's 15 mm \
                       references",
        ..E
    },
    KeyRange {
        key: "law.estimator.c_bar",
        unit: "model units",
        range: closed(Num(0.0), Num(1e6)),
        usual: closed(Num(0.0), Num(1.0)),
        reason: "c̄ regularises the normaliser 1 + ΨᵀPΨ + c̄ΨᵀΨ (eqs. 7–8): zero or positive, \
                 bounded like p0",
        usual_reason: "ΨᵀΨ is of order 10³ (mm and V): c̄ > 1 divides every update by a thousand",
        ..E
    },
    KeyRange {
        key: "law.estimator.dead_zone.quantisation_mm",
        unit: "mm",
        range: closed(Num(0.0), TravelMm(0.5)),
        usual: closed(Num(0.0), Num(1.0)),
        reason: "the output's quantisation step q of δ_eff = max(δ, k·√(q²/12 + σ²)): zero or \
                 positive, and a zone beyond the travel freezes the estimator for good",
        usual_reason: "the rig's encoder count is 0.039 mm; a step above 1 mm is no position \
                       sensor of this rig",
        ..E
    },
    KeyRange {
        key: "law.estimator.dead_zone.noise_std_mm",
        unit: "mm",
        range: closed(Num(0.0), TravelMm(0.5)),
        usual: closed(Num(0.0), Num(0.2)),
        reason: "the output noise σ of δ_eff = max(δ, k·√(q²/12 + σ²)): a standard deviation, \
                 zero or positive",
        usual_reason: "match `plant.sensors.noise_std_m` (in mm); above 0.2 mm the zone hides \
                       errors of a seventy-fifth of the paper's references",
        ..E
    },
    KeyRange {
        key: "law.estimator.dead_zone.k",
        range: closed(Num(0.0), Num(100.0)),
        usual: closed(Num(1.0), Num(10.0)),
        reason: "the multiple of the measurement's σ in δ_eff = max(δ, k·σ_y): zero or positive",
        usual_reason: "the prediction error carries about 2.4 σ_y of noise: k below 1 lets most \
                       noise through, above 10 hides real errors",
        ..E
    },
    KeyRange {
        key: "law.estimator.projection.a_rel",
        range: closed(Num(0.0), Num(10.0)),
        usual: closed(Num(0.05), Num(1.0)),
        reason: "the a-parameters stay within a_rel·|θ(0)| + a_abs of θ(0): a fraction, zero or \
                 positive",
        usual_reason: "the paper reports its a's within about 30 % of θ(0); above 100 % the box \
                       admits a sign change of a₁",
        ..E
    },
    KeyRange {
        key: "law.estimator.projection.a_abs",
        range: closed(Num(0.0), Num(10.0)),
        usual: closed(Num(0.0), Num(0.1)),
        reason: "an absolute addition to the a-parameters' half-width: zero or positive",
        usual_reason: "the a's are of order 1 (own) and 0.01 (cross): 0.1 opens the cross terms \
                       tenfold",
        ..E
    },
    KeyRange {
        key: "law.estimator.projection.b_min",
        unit: "mm/V",
        range: closed(Num(-1.0), Num(1.0)),
        usual: closed(Num(-0.1), Num(0.0)),
        reason: "the b's lower bound; |b| above 1 mm/V per tick is 400 mm/s per volt, beyond \
                 this rig",
        usual_reason: "the paper reports its b's within −0.02 … 0.04 mm/V",
        ..E
    },
    KeyRange {
        key: "law.estimator.projection.b_max",
        unit: "mm/V",
        range: closed(Num(-1.0), Num(1.0)),
        usual: closed(Num(0.0), Num(0.1)),
        reason: "the b's upper bound (at least b_min); |b| above 1 mm/V per tick is beyond this \
                 rig",
        usual_reason: "the paper reports its b's within −0.02 … 0.04 mm/V",
        ..E
    },
    KeyRange {
        key: "law.estimator.projection.own_b_min",
        unit: "mm/V",
        range: closed(Num(-1.0), Num(1.0)),
        usual: closed(Num(0.0), Num(0.01)),
        reason: "the lower bound of the leading own-input b, b(i,i)₁ (at most b_max)",
        usual_reason: "a push moves its own mass forward: b(i,i)₁ > 0; θ(0)'s are 0.0025 and \
                       0.012 mm/V",
        ..E
    },
    KeyRange {
        key: "law.estimator.excitation.window_ticks",
        unit: "ticks",
        range: closed(Num(1.0), Num(4e6)),
        usual: closed(Num(40.0), Num(40000.0)),
        reason: "the window N of F(k) = (1 − 1/N) F(k−1) + ΨΨᵀ: at least one tick; 4·10⁶ \
                 ticks is almost three hours",
        usual_reason: "below 40 ticks (0.1 s) the window is shorter than the slowest mode's \
                       230 ms period; above 100 s it remembers excitation long gone",
        ..E
    },
    KeyRange {
        key: "law.estimator.excitation.lambda_min",
        unit: "model units²",
        range: closed(Num(0.0), Num(1e12)),
        usual: closed(Num(0.0), Num(1e3)),
        reason: "the threshold on λ_min(F): an eigenvalue of a positive semi-definite matrix, \
                 zero (monitor only) or positive",
        usual_reason: "at rest with encoder flicker λ_min(F) is about 10⁻⁶ (mm²) over 1 s; a \
                       threshold above 10³ never opens",
        ..E
    },
    KeyRange {
        key: "law.estimator.leakage",
        unit: "1/tick",
        range: closed_open(Num(0.0), Num(1.0)),
        usual: closed(Num(0.0), Num(1e-3)),
        reason: "σ of θ(k) −= σ(θ(k−1) − θ(0)): a fraction per tick, below 1",
        usual_reason: "σ = 10⁻³ pulls θ back to θ(0) within 1000 ticks (2.5 s): the estimator \
                       cannot learn anything slower",
        ..E
    },
    // [law] pid: m1, m2
    KeyRange {
        key: "law.*.kp_v_per_m",
        unit: "V/m",
        range: closed(Num(0.0), Num(1e6)),
        usual: closed(Num(0.0), Num(2.3e5)),
        reason: "1e6 V/m turns a quarter of an encoder count (9.8 µm) into the full 9 V: beyond, \
                 the law is a relay on quantisation",
        usual_reason: "above 2.3·10⁵ V/m one encoder count (39 µm) of error saturates the motor",
        ..E
    },
    KeyRange {
        key: "law.*.ki_v_per_m_s",
        unit: "V/(m·s)",
        range: closed(Num(0.0), Num(1e8)),
        usual: closed(Num(0.0), Num(1e6)),
        reason: "1e8 V/(m·s) integrates one encoder count to the rail in a tick: no slower law \
                 is left",
        usual_reason: "above 10⁶ V/(m·s) the integral time Kp/Ki of any usual Kp is below a tick",
        ..E
    },
    KeyRange {
        key: "law.*.kd_v_s_per_m",
        unit: "V·s/m",
        range: closed(Num(0.0), Num(1e4)),
        usual: closed(Num(0.0), Num(573.0)),
        reason: "1e4 V·s/m gives 9 V from a speed of 0.9 mm/s, a twentieth of one count per tick",
        usual_reason: "above 573 V·s/m one encoder count per tick (15.7 mm/s) saturates the motor",
        ..E
    },
    KeyRange {
        key: "law.*.derivative_filter_s",
        unit: "s",
        range: open_closed(Num(0.0), Num(10.0)),
        usual: closed(Num(TICK_S * 0.5), Num(1.0)),
        reason: "a positive time constant; beyond 10 s the derivative is filtered away",
        usual_reason: "below half a tick the filter does nothing, above 1 s it removes the \
                       derivative action at the rig's modes",
        ..E
    },
    KeyRange {
        key: "law.*.tracking_time_s",
        unit: "s",
        range: closed(Num(0.0), Num(100.0)),
        reason: "0 picks √(Ti·Td); a positive anti-windup time beyond 100 s never unwinds",
        ..E
    },
    // [law] open_loop: m1, m2 (volts)
    KeyRange {
        key: "law.*.kind",
        values: "`zero`, `constant`, `sine`, `square`, `step`, `chirp`, `prbs`, `multisine` or `noise`",
        reason: "open_loop's voltage signals",
        ..E
    },
    KeyRange {
        key: "law.*.value",
        unit: "V",
        range: closed(Num(-1000.0), Num(1000.0)),
        usual: closed(Rail(-1.0), Rail(1.0)),
        reason: "no amplifier of this rig reaches 1 kV: a typo",
        usual_reason: "the command is clipped at the rail u_max_v (9 V)",
        ..E
    },
    KeyRange {
        key: "law.*.amplitude",
        kinds: &["step"],
        unit: "V",
        range: closed(Num(-2000.0), Num(2000.0)),
        usual: closed(Rail(-2.0), Rail(2.0)),
        reason: "a step from offset to offset + amplitude, both within ±1 kV",
        usual_reason: "a step larger than rail to rail is clipped",
        ..E
    },
    KeyRange {
        key: "law.*.amplitude",
        kinds: WAVES,
        unit: "V",
        range: closed(Num(0.0), Num(1000.0)),
        usual: closed(Num(0.0), Rail(1.0)),
        reason: "half the peak-to-peak, so not negative (a sign is a phase: use phase_rad); no \
                 amplifier of this rig reaches 1 kV",
        usual_reason: "the command is clipped at the rail u_max_v (9 V): the excitation is not \
                       the one written",
        ..E
    },
    KeyRange {
        key: "law.*.offset",
        kinds: OFFSETS,
        unit: "V",
        range: closed(Num(-1000.0), Num(1000.0)),
        usual: closed(Rail(-1.0), Rail(1.0)),
        reason: "no amplifier of this rig reaches 1 kV: a typo",
        usual_reason: "the command is clipped at the rail u_max_v (9 V)",
        ..E
    },
    KeyRange {
        key: "law.*.std_dev",
        kinds: &["noise"],
        unit: "V",
        range: closed(Num(0.0), Num(1000.0)),
        usual: closed(Num(0.0), Rail(1.0 / 3.0)),
        reason: "no amplifier of this rig reaches 1 kV: a typo",
        usual_reason: "above a third of the rail more than 0.3 % of the samples are clipped",
        ..E
    },
    // [reference] m1, m2 (metres, from the static equilibrium)
    KeyRange {
        key: "reference.*.kind",
        values: "`zero`, `constant`, `sine`, `square`, `step`, `chirp`, `prbs`, `multisine` or `noise`",
        ..E
    },
    KeyRange {
        key: "reference.*.value",
        unit: "m",
        range: closed(Travel(-1.0), Travel(1.0)),
        usual: closed(Soft(-1.0), Soft(1.0)),
        reason: "a position the mass can reach: between the end stops, measured from the static \
                 equilibrium (±75 mm on the paper rig)",
        usual_reason: "beyond the soft limits, 5 mm inside the end stops, a physical rig trips \
                       its soft-limit fault",
        ..E
    },
    KeyRange {
        key: "reference.*.amplitude",
        kinds: &["step"],
        unit: "m",
        range: closed(Travel(-2.0), Travel(2.0)),
        usual: closed(Soft(-2.0), Soft(2.0)),
        reason: "a step from offset to offset + amplitude, both between the end stops (offset + \
                 amplitude is checked too)",
        usual_reason: "beyond the soft limits, 5 mm inside the end stops, a physical rig trips \
                       its soft-limit fault",
        ..E
    },
    KeyRange {
        key: "reference.*.amplitude",
        kinds: WAVES,
        unit: "m",
        range: closed(Num(0.0), Travel(1.0)),
        usual: closed(Num(0.0), Soft(1.0)),
        reason: "half the peak-to-peak, so not negative (a sign is a phase: use phase_rad), and \
                 the peak |offset| + amplitude must lie between the end stops (±75 mm from the \
                 equilibrium on the paper rig)",
        usual_reason: "beyond the soft limits, 5 mm inside the end stops, a physical rig trips \
                       its soft-limit fault",
        ..E
    },
    KeyRange {
        key: "reference.*.offset",
        kinds: OFFSETS,
        unit: "m",
        range: closed(Travel(-1.0), Travel(1.0)),
        usual: closed(Soft(-1.0), Soft(1.0)),
        reason: "a position between the end stops, from the static equilibrium",
        usual_reason: "beyond the soft limits, 5 mm inside the end stops, a physical rig trips \
                       its soft-limit fault",
        ..E
    },
    KeyRange {
        key: "reference.*.std_dev",
        kinds: &["noise"],
        unit: "m",
        range: closed(Num(0.0), Travel(1.0)),
        usual: closed(Num(0.0), Soft(1.0 / 3.0)),
        reason: "a spread larger than the travel to the end stops is not a reference",
        usual_reason: "above a third of the travel to the soft limits, more than 0.3 % of the \
                       samples lie beyond them",
        ..E
    },
    KeyRange {
        key: "reference.*.frequency_hz",
        kinds: &["sine"],
        unit: "Hz",
        range: closed_open(Num(0.0), Num(NYQUIST_HZ)),
        usual: closed(Num(0.0), Num(20.0)),
        reason: BELOW_NYQUIST,
        usual_reason: "above 20 Hz, three times the rig's highest mode (7.3 Hz), a millimetre \
                       sine on M1 already needs more than the motors' 36 N",
        ..E
    },
    KeyRange {
        key: "reference.*.frequency_hz",
        kinds: &["square"],
        unit: "Hz",
        range: open(Num(0.0), Num(NYQUIST_HZ)),
        usual: closed(Num(0.0), Num(20.0)),
        reason: BELOW_NYQUIST,
        usual_reason: CANNOT_FOLLOW,
        ..E
    },
    KeyRange {
        key: "reference.*.f0_hz",
        unit: "Hz",
        range: closed_open(Num(0.0), Num(NYQUIST_HZ)),
        usual: closed(Num(0.0), Num(20.0)),
        reason: BELOW_NYQUIST,
        usual_reason: CANNOT_FOLLOW,
        ..E
    },
    KeyRange {
        key: "reference.*.f1_hz",
        unit: "Hz",
        range: closed_open(Num(0.0), Num(NYQUIST_HZ)),
        usual: closed(Num(0.0), Num(20.0)),
        reason: BELOW_NYQUIST,
        usual_reason: CANNOT_FOLLOW,
        ..E
    },
    KeyRange {
        key: "law.*.frequency_hz",
        kinds: &["sine"],
        unit: "Hz",
        range: closed_open(Num(0.0), Num(NYQUIST_HZ)),
        reason: BELOW_NYQUIST,
        ..E
    },
    KeyRange {
        key: "law.*.frequency_hz",
        kinds: &["square"],
        unit: "Hz",
        range: open(Num(0.0), Num(NYQUIST_HZ)),
        reason: BELOW_NYQUIST,
        ..E
    },
    KeyRange {
        key: "law.*.f0_hz",
        unit: "Hz",
        range: closed_open(Num(0.0), Num(NYQUIST_HZ)),
        reason: BELOW_NYQUIST,
        ..E
    },
    KeyRange {
        key: "law.*.f1_hz",
        unit: "Hz",
        range: closed_open(Num(0.0), Num(NYQUIST_HZ)),
        reason: BELOW_NYQUIST,
        ..E
    },
    KeyRange {
        key: "{reference,law}.*.cutoff_hz",
        unit: "Hz",
        range: open(Num(0.0), Num(NYQUIST_HZ)),
        reason: BELOW_NYQUIST,
        ..E
    },
    KeyRange {
        key: "{reference,law}.*.phase_rad",
        unit: "rad",
        range: closed(Num(-2.0 * PI), Num(2.0 * PI)),
        reason: "a phase is defined modulo 2π",
        ..E
    },
    KeyRange {
        key: "{reference,law}.*.at_s",
        unit: "s",
        range: closed(Num(0.0), Num(DAY_S)),
        usual: closed_open(Num(0.0), Duration(1.0)),
        reason: "a time of the run, at most a day",
        usual_reason: "a step at or after the end of the run never happens",
        ..E
    },
    KeyRange {
        key: "{reference,law}.*.duration_s",
        unit: "s",
        range: open_closed(Num(0.0), Num(DAY_S)),
        reason: "the chirp's sweep time, positive and at most a day",
        ..E
    },
    KeyRange {
        key: "{reference,law}.*.clock_ticks",
        unit: "ticks",
        range: closed(Num(1.0), Num(DAY_S * RATE_HZ)),
        usual: closed(Num(1.0), Num(400.0)),
        reason: "at least one tick per bit, at most a day",
        usual_reason: "bits longer than 1 s excite only the static gain (the slowest mode's \
                       period is 0.23 s)",
        ..E
    },
    KeyRange {
        key: "{reference,law}.*.register_bits",
        unit: "bits",
        range: closed(Num(2.0), Num(32.0)),
        reason: "the LFSR's length: maximal-length taps are tabulated for 2 to 32 bits",
        ..E
    },
    KeyRange {
        key: "{reference,law}.*.seed",
        values: "a whole number in [0, 2⁶³)",
        reason: "any seed is as good as any other",
        ..E
    },
    // [metrics]
    KeyRange {
        key: "metrics.window.start_s",
        unit: "s",
        range: closed_open(Num(0.0), Duration(1.0)),
        reason: "a time of the run, before its end",
        ..E
    },
    KeyRange {
        key: "metrics.window.end_s",
        unit: "s",
        range: open_closed(Num(0.0), Duration(1.0)),
        reason: "a time of the run, after start_s and at most the duration",
        ..E
    },
    KeyRange {
        key: "metrics.suppression",
        values: "true or false",
        ..E
    },
    // [identify]
    KeyRange {
        key: "identify.na",
        range: closed(Num(1.0), Num(8.0)),
        reason: "an order of at least 1; 8 is four times the rig's two modes per axis",
        ..E
    },
    KeyRange {
        key: "identify.nb",
        range: closed(Num(1.0), Num(8.0)),
        reason: "an order of at least 1; 8 is four times the rig's two modes per axis",
        ..E
    },
    KeyRange {
        key: "identify.skip_s",
        unit: "s",
        range: closed_open(Num(0.0), Duration(1.0)),
        reason: "a time of the run, before its end",
        ..E
    },
    KeyRange {
        key: "identify.write",
        max_chars: Some(PATH_CHARS),
        values: "a path (at most 4096 characters)",
        ..E
    },
    // [outputs]
    KeyRange {
        key: "outputs.*",
        values: "true or false (`trace`, `plots`, `pole_analysis`)",
        ..E
    },
    // [serial]
    KeyRange {
        key: "serial.port",
        max_chars: Some(PATH_CHARS),
        values: "a non-empty device path (at most 4096 characters)",
        ..E
    },
    KeyRange {
        key: "serial.stale_ms",
        unit: "ms",
        range: closed(
            Num(super::super::schema::STALE_MS_MIN),
            Num(super::super::schema::STALE_MS_MAX),
        ),
        reason: "no sample for this long stops the law: at least two 2.5 ms tick periods, so one \
                 late sample never stops it; at most half a second, the rig's own watchdog \
                 zeroes it much sooner anyway",
        ..E
    },
    KeyRange {
        key: "serial.encoder_sign",
        values: "[s1, s2], each 1 or -1",
        reason: "the commissioned direction of each encoder (`rig commission`): -1 flips an \
                 encoder wired backwards, so +V reads as up",
        ..E
    },
    KeyRange {
        key: "serial.encoder_offset_counts",
        unit: "counts",
        values: "[c1, c2], integers",
        reason: "the raw count read as 0 m on each axis, taken before the sign",
        ..E
    },
    KeyRange {
        key: "serial.miss_policy",
        values: "\"hold\" or \"decay\"",
        reason: "what the armed rig does with a command that did not arrive in time: hold the \
                 last voltages, or decay them to 0 V over the watchdog's ticks; the watchdog \
                 stays the hard stop either way",
        ..E
    },
    KeyRange {
        key: "serial.baud",
        unit: "baud",
        range: closed(Num(230_400.0), Num(12_000_000.0)),
        reason: "a SAMPLE stream at 400 Hz needs 230400; 12 Mbaud is the fastest USB-serial \
                 adapter",
        ..E
    },
];

/// Every key of a model file (an ARX model, `assets/models/*.toml`), as a scenario's law or ARX
/// plant uses it.
pub static MODEL_KEYS: &[KeyRange] = &[
    KeyRange {
        key: "name",
        max_chars: Some(100),
        values: "at most 100 characters",
        ..E
    },
    KeyRange {
        key: "description",
        max_chars: Some(10_000),
        values: "at most 10 000 characters",
        reason: "read by people",
        ..E
    },
    KeyRange {
        key: "output_unit",
        values: "`mm` or `m`",
        reason: "θ's unit (docs/design.md §9)",
        ..E
    },
    KeyRange {
        key: "input_unit",
        values: "`V`",
        reason: "the rig's inputs are motor voltages",
        ..E
    },
    KeyRange {
        key: "sample_rate_hz",
        unit: "Hz",
        range: closed(Num(RATE_HZ), Num(RATE_HZ)),
        reason: "the loop runs at 400 Hz: a model sampled at another rate has other poles and \
                 delays (its a's and b's describe other steps than 2.5 ms)",
        ..E
    },
    KeyRange {
        key: "outputs",
        range: closed(Num(AXES as f64), Num(AXES as f64)),
        reason: "the rig has two masses",
        ..E
    },
    KeyRange {
        key: "na",
        range: closed(Num(1.0), Num(8.0)),
        reason: "as `[identify] na`",
        ..E
    },
    KeyRange {
        key: "nb",
        range: closed(Num(1.0), Num(8.0)),
        reason: "as `[identify] nb`",
        ..E
    },
    KeyRange {
        key: "theta",
        unit: "mm, mm/V",
        range: closed(Num(-1e3), Num(1e3)),
        reason: "a's of a polynomial with roots in |z| ≤ 1.5 are at most C(8, 4)·1.5⁴ ≈ 354; \
                 b = 1000 mm/V would move a mass 9 m in a tick",
        ..E
    },
];
