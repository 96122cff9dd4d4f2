//! Rotor fault detection on board: which rotor lost its thrust, from the gyro and the rotor
//! commands only.
//!
//! The body torque the airframe feels follows from the gyro through Euler's equation,
//! `τ = J ω̇ + ω × J ω`. The torque the rotors should deliver follows from the commands through
//! the motors' first-order lag and the arm geometry: a thrust `T_i` at hub `(x_i, y_i)` gives the
//! roll/pitch torque `T_i (y_i, -x_i)`. Their difference, averaged over a short window, is the
//! residual torque `r`. A rotor that delivers `ΔT_i` less than it was asked leaves
//! `r = -ΔT_i (y_i, -x_i)`: the residual points away from that rotor's arm, and (at hover) its
//! size over the arm and the commanded thrust is the fraction lost. Each rotor's direction is 90° from its
//! neighbours', so the direction alone names the rotor; the yaw axis, where the propellers'
//! drag torque and their spin-up reaction are poorly known, does not name one (it only tells a
//! blade gone from a propeller stalled, below).
//!
//! A rotor that stops takes its spin too. The rotors' angular momentum about the thrust axis,
//! `h = Σ s_i I_p ω_i` with `T_i = k_f ω_i²`, turns with the airframe and torques it by
//! `-ω × h ẑ`; the pairs cancel in steady flight, but on the Crazyflie one rotor's momentum at
//! 20 rad/s of tumble is as large a torque as its thrust's. The model carries it, and each
//! rotor's signature, the torque the airframe misses if that rotor stops, is its thrust's less
//! its spin's gyroscopic torque. Where a signature is small (a rotor asked for little, or its
//! two parts cancelling in a tumble) the step says nothing of that rotor: it neither carries a
//! declaration on nor breaks it.
//!
//! A collision also leaves a residual (the contact's torque), but for the contact's duration only,
//! 10-40 ms on these airframes, and in the direction of the blow: a fault is declared when one
//! rotor explains the residual (direction within `max_angle_deg`) with a loss of at least
//! `min_loss` of its signature for `persistence_s`, every conclusive step between explaining it
//! (the spin-up of a stalled propeller, which the persistence outlasts, goes on whether a step
//! shows it or not). Naming and keeping differ: a rotor is named when the residual lies
//! within `max_angle_deg` of its signature, and it stays the candidate while the residual lies
//! within 45° of it (halfway to a neighbouring arm; `max_angle_deg` where that is wider) and no
//! other rotor explains it, so that one step of a tumble's noise does not start the persistence
//! over. A declared rotor is not withdrawn over steps that say nothing of it, even where another
//! rotor explains the residual then: only a step of its own that shows it delivering withdraws it.
//!
//! The quiet path. A touch that stalls a propeller moves the airframe too. To take `ΔL` of
//! spin from a propeller, or to keep its motor from giving it back, an obstacle must torque it
//! about its axis with a force in the rotor plane at most the propeller's radius `R` out: an
//! impulse of at least `ΔL / R` in that plane, which the accelerometer feels in the body-xy
//! specific force (the thrust acts along body z only). Thrust ~ spin², so a rotor whose motor
//! drives it to `T` and that delivers less than `1 - min_loss` of it misses
//! `ΔL = (I_p / sqrt(k_f)) sqrt(T) (1 - sqrt(1 - min_loss))` of spin. A window `W` at least as
//! long as a touch and as the motor's time constant `τ` holds that impulse whole: a brief
//! touch's, and a steady rub's that holds the propeller against its motor (a force of at least
//! `ΔL / (R τ)` all along). The window's mean body-xy specific force is then at least
//! `ΔL / (R m W)`. A contact's own torque can look like a lost rotor as well, but it leaves the
//! thrust: a lost rotor also takes its thrust out of the body-z specific force, and the
//! detector asks for half the named loss there (the accelerometer's filter and the model's
//! errors take the rest). A contact only beginning has little impulse yet, but its torque can
//! look like a lost rotor and, the airframe tilted, its push can take specific force off body
//! z: over the candidate's own steps the mean body-xy specific force must stay under
//! `contact_mps2` (above the vibration). With `[quiet]`, where every window's mean stayed under
//! that bound for `horizon_s` before the rotor first explained the residual and since, the
//! push stayed small and the thrust fell short, the fault is declared and confirmed after the
//! quiet persistence: a hover failure is answered in tens of milliseconds, where waiting out a
//! touch lets the airframe tip over. The horizon is longer than a touch's shortfall: an airframe rubbing along an
//! obstacle touches it again and again, and its rubs can take thrust from several rotors at
//! once. Steady flight's drag counts as a touch: where it exceeds the bound (about 2.7 m/s on
//! the Crazyflie) only the slower path answers.
//!
//! The reaction path. A motor drives a stalled propeller back to speed, or holds against the
//! obstacle that stalls it, with the smaller of `I_p Δω / τ` (its first-order lag on the spin
//! it misses) and its torque limit, and that torque's reaction yaws the airframe against the
//! propeller's spin. A blade gone leaves the motor nothing to drive, and only its drag torque,
//! `k_m T`, missing the other way. With `[reaction]`, a rotor that explains the residual, and
//! whose yaw residual stays above the drag torque's less half that smallest motor torque at
//! every such step for `persistence_s`, with at least the path's `min_loss` of the signature
//! missing over those steps on the mean, is declared (each step's fit carries the gyro's
//! noise and can dip under that loss where the mean does not, down to naming's `min_loss`;
//! the motor's torque at that loss still exceeds the tolerance). Steps that say nothing of
//! the rotor do not break that streak (in a tumble the rate loop can ask a lost rotor for too
//! little to show anything for a hundred milliseconds): it is declared at such a step once
//! the persistence has passed. The slow path is not: a stalled
//! propeller spins up over those steps, so it needs a step that still shows the loss. A
//! declaration is confirmed as any other, or (with `confirm`) at the first step where its
//! rotor has shown no motor's reaction for that persistence and the body-z specific force
//! over those steps falls short by no more than the rotor's whole thrust (its mean over them;
//! `MAX_LOSS` of it, for the model's errors): two neighbouring propellers
//! stalled at once, whose motors' reactions cancel about yaw, are the reaction test's blind
//! spot, and the second one's thrust is missing too.
//!
//! A touch that breaks one propeller often stalls its neighbour too, and while that one spins
//! back up its missing thrust and spin bend the residual off the candidate's signature and
//! shrink the loss its fit finds: in a tumble, where the spins' gyroscopic torques turn the
//! signatures off their 90°, often under the reaction path's bound. Where the candidate's own
//! fit does not explain the residual with no motor's reaction felt, the residual is split
//! between the candidate and one other rotor (their signatures at least 17.5° apart): the
//! candidate gone, the other short by a fraction of its signature, and the yaw residual what
//! that leaves, the other's motor driving its propeller back included (its first-order lag on
//! the spin it misses; its spin is short by `1 - sqrt(1 - b)` where its thrust is short by
//! `b`, so the two parts of its signature are not short alike). Where that fits, the step
//! explains the candidate with no reaction of its own: a propeller of the candidate's that is
//! held still, not gone, adds its motor's reaction, at least twice the tolerance. Where there
//! is no candidate yet and no rotor's own fit explains the residual with no reaction felt
//! (the neighbour's loss can turn it more than the naming angle off the broken rotor's
//! signature, or shrink the loss its fit finds), the split that fits the yaw residual best
//! starts one, if its share of the rotor gone is at least the reaction path's `min_loss`.
//!
//! Two limits on what keeps and declares a candidate. A declared rotor whose own step points
//! at it (within `max_angle_deg`) with more missing than a rotor can give is not shown
//! delivering: where the accelerometer feels no push (the quiet path's touch-window mean
//! under its `contact_mps2`) the step says nothing of it, where it does a contact may be
//! giving that torque, and the declaration is withdrawn as over any steps that do not explain
//! it (three of its own in a row, `WITHDRAW_AFTER_S`), counting only steps that ask it for
//! its hover share at least (`MIN_ASKED_TO_WITHDRAW`: under it, in a tumble, a gone rotor's
//! thrust torque and its missing spin's gyroscopic torque can cancel, and its residual pass
//! through nothing); one still unconfirmed twice the hold after its rotor first explained the
//! residual is withdrawn. And the reaction path's streak, carried over steps that say nothing
//! of its rotor, declares only once its conclusive steps span a residual window: one window's
//! worth of evidence, not one step's.
//!
//! The ground. An airframe on the ground, or bouncing on it, is pushed by it at a foot, an arm
//! or a rotor, for as long as it lies there: a torque the model does not have, and not the
//! brief one of a collision. While the flight computer's height (the pose it is sent, its
//! centre above the ground plane, carried forward over the pose's age at its vertical speed) is
//! within the airframe's reach of the ground (a rotor disc's farthest point from the centre),
//! every step says nothing of any rotor, and no residual is split
//! ([`FaultDetector::near_ground`]): no rotor is named and nothing is confirmed there. What
//! the air left goes on as over any steps that say nothing: a declaration stands (withdrawn
//! once unconfirmed twice the hold after its rotor first explained the residual), and a
//! reaction-path streak begun in the air can still declare its rotor.

use nalgebra::{Vector2, Vector3};

use crate::config::AirframeModel;

mod config;
mod judge;
mod split;
mod touch;
pub use config::{FaultConfig, QuietConfig, ReactionConfig, SpinConfig};
use touch::TouchTest;

/// Smallest signature of a rotor for its step to say anything of it: the roll/pitch torque of
/// this fraction of its hover share at its arm. The quiet path also asks the candidate's
/// modelled thrust to have stayed at least this fraction of the hover share (its touch bound
/// follows from that thrust).
const MIN_ASKED: f64 = 0.5;

/// Smallest signature of a declared rotor, in its hover share's torque at its arm, for a step
/// that does not explain the residual to count against it (twice `MIN_ASKED`): withdrawing a
/// declaration takes a step that would clearly show the rotor delivering.
const MIN_ASKED_TO_WITHDRAW: f64 = 1.0;

/// Smallest sine of the angle between two rotors' signatures for the residual to be split
/// between them (17.5°): nearer, the split is ill-conditioned. In a tumble the spins'
/// gyroscopic torques turn neighbouring rotors' signatures to within 25-30° of each other
/// (sines of 0.42-0.47 a few tens of milliseconds after pole impacts), where the split must
/// still work; at this bound a model error of 10 % of a signature moves the shares by at most
/// 33 %, inside the window a blade gone is held to ([`ReactionConfig::min_loss`] to
/// `MAX_LOSS`), and the yaw residual must fit the split as well.
const MIN_PAIR_SIN: f64 = 0.3;

/// Largest loss that names a rotor: a rotor cannot deliver less than nothing, and 30 % covers
/// the model's errors in thrust and inertia. More is some other torque (a contact's).
const MAX_LOSS: f64 = 1.3;

/// Cosine of the largest angle between the residual and a candidate's signature that keeps it
/// the candidate while no other rotor explains the residual: 45°, halfway to a neighbouring
/// arm's (90° away at hover; in a tumble the spins' gyroscopic torques move the signatures).
const HOLD_COS: f64 = std::f64::consts::FRAC_1_SQRT_2;

/// How long a declared rotor's own steps must fail to explain the residual before the
/// declaration is withdrawn (s): at the third failing step in a row of 2 ms rate steps, so
/// that one or two steps' excursion (the gyro's 80 Hz filter alone spreads a disturbance
/// over 2 ms) do not undo it.
const WITHDRAW_AFTER_S: f64 = 0.004;

/// A rotor declared faulty.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotorFault {
    /// Rotor index (0-based, the vehicle file's order).
    pub rotor: usize,
    /// Time of the rate step that declared it (s).
    pub t: f64,
    /// Fraction of its signature found missing (at hover, of its modelled thrust), averaged
    /// over the persistence.
    pub loss: f64,
}

/// One rate step's record: t, ω, rotor torque less the gyroscopic terms (roll/pitch, and
/// yaw), and each rotor's stop signature.
type Step = (
    f64,
    Vector3<f64>,
    Vector2<f64>,
    f64,
    [Vector2<f64>; 4],
    [Vector2<f64>; 4],
);

/// A reaction-path streak: rotor `rotor`'s steps from `since` to `last` all felt no motor's
/// reaction.
#[derive(Debug, Clone, Copy)]
struct Streak {
    rotor: usize,
    since: f64,
    last: f64,
    steps: u32,
    /// Sum of the rotor's modelled thrust over the steps (N).
    thrust: f64,
    /// Sum of its fits' losses over the steps.
    loss: f64,
}

impl Streak {
    fn mean_thrust(&self) -> f64 {
        self.thrust / f64::from(self.steps)
    }

    fn mean_loss(&self) -> f64 {
        self.loss / f64::from(self.steps)
    }
}

/// The detector's state.
#[derive(Debug, Clone)]
pub struct FaultDetector {
    cfg: FaultConfig,
    inertia: Vector3<f64>,
    arms: [Vector2<f64>; 4],
    hover: f64,
    tau: f64,
    mass: f64,
    /// Propeller radius (m).
    radius: f64,
    /// `I_p / sqrt(k_f)` of the rotors (N m s per sqrt(N)).
    momentum_per_sqrt_thrust: f64,
    /// Spin direction times `I_p / sqrt(k_f)` of each rotor: its angular momentum about body z
    /// per square root of its thrust.
    momentum: [f64; 4],
    /// Spin direction of each rotor (+1 counter-clockwise about body z).
    spin: [f64; 4],
    /// Drag torque about the rotor axis per thrust (m).
    yaw_moment: f64,
    /// The reaction path's smallest loss and half the smallest torque a motor drives a
    /// propeller back with while it is that short of its hover thrust (N m; `None` without
    /// the path, or where the rotors' spin is not modelled).
    reaction: Option<(f64, f64)>,
    /// The candidate's reaction-path streak: its steps since the streak began all felt no
    /// motor's reaction.
    unloaded: Option<Streak>,
    /// Since when the declared rotor's own steps have not explained the residual.
    failing_since: Option<f64>,
    /// (dt, 1 - exp(-dt / tau)) of the last step: the loop's dt rarely changes.
    lag: (f64, f64),
    cos_max: f64,
    modelled: Option<[f64; 4]>,
    last_t: Option<f64>,
    /// The last rate steps ([`Step`]).
    history: std::collections::VecDeque<Step>,
    /// (rotor, since, sum of losses, steps, its smallest modelled thrust since).
    candidate: Option<(usize, f64, f64, u32, f64)>,
    fault: Option<RotorFault>,
    confirmed: Option<f64>,
    withdrawn: Vec<RotorFault>,
    /// The quiet path's touch test (`None`: no quiet path).
    touch: Option<TouchTest>,
    /// Whether the ground may be touching the airframe ([`FaultDetector::near_ground`]).
    near_ground: bool,
}

impl FaultDetector {
    /// A detector for `airframe` (the stack's nominal model).
    pub fn new(cfg: FaultConfig, airframe: &AirframeModel) -> Self {
        let hover = airframe.mass * crate::GRAVITY / 4.0;
        let mut d = Self {
            touch: None,
            cfg,
            inertia: airframe.inertia_diag,
            arms: airframe.rotor_pos_body.map(|p| Vector2::new(p.y, -p.x)),
            tau: airframe.motor_tau,
            mass: airframe.mass,
            radius: airframe.rotor_radius,
            momentum_per_sqrt_thrust: airframe.rotor_momentum_per_sqrt_thrust,
            momentum: airframe
                .rotor_spin
                .map(|s| s * airframe.rotor_momentum_per_sqrt_thrust),
            spin: airframe.rotor_spin,
            yaw_moment: airframe.yaw_moment_per_thrust,
            // A motor with lag τ drives a spin deficit Δω back at I_p Δω / τ; a propeller
            // min_loss short of its hover thrust misses Δω = ω_h (1 - sqrt(1 - min_loss)),
            // and I_p ω_h is its hover momentum.
            reaction: cfg
                .reaction
                .filter(|_| airframe.rotor_momentum_per_sqrt_thrust > 0.0)
                .map(|r| {
                    let half = 0.5
                        * airframe.rotor_momentum_per_sqrt_thrust
                        * hover.sqrt()
                        * (1.0 - (1.0 - r.min_loss).sqrt())
                        / airframe.motor_tau;
                    (r.min_loss, half)
                }),
            unloaded: None,
            failing_since: None,
            lag: (f64::NAN, 0.0),
            cos_max: cfg.max_angle_deg.to_radians().cos(),
            hover,
            modelled: None,
            last_t: None,
            history: std::collections::VecDeque::new(),
            candidate: None,
            fault: None,
            confirmed: None,
            withdrawn: Vec::new(),
            near_ground: false,
        };
        // A candidate's thrust is at least the floor of the rotors that can be named: means
        // under that rotor's bound can never shut the path. The record reaches back to the
        // shortfall's baseline, a window before the residual's window at the candidate's
        // start, which is at most `respond_after_s` ago; the means to the horizon before it.
        let floor = d.touch_change(MIN_ASKED * d.hover);
        d.touch = cfg.quiet.map(|q| {
            let since = cfg.respond_after_s + cfg.window_s;
            TouchTest::new(
                q.touch_window_s,
                since + q.touch_window_s,
                since + q.horizon_s,
                floor / q.touch_window_s,
            )
        });
        d
    }

    /// The rotor declared faulty now (pending confirmation, or confirmed).
    pub fn fault(&self) -> Option<RotorFault> {
        self.fault
    }

    /// Declarations that stopped before they were confirmed, in order.
    pub fn withdrawn(&self) -> &[RotorFault] {
        &self.withdrawn
    }

    /// Withdraw the pending declaration: detection starts over.
    fn withdraw(&mut self) {
        if let Some(f) = self.fault.take() {
            self.withdrawn.push(f);
        }
        self.failing_since = None;
        self.candidate = None;
        self.unloaded = None;
    }

    /// When the declared fault was confirmed (it held `respond_after_s`), once it is.
    pub fn confirmed(&self) -> Option<f64> {
        self.confirmed
    }

    /// The smallest body-xy velocity change (m/s) of a touch that leaves a rotor whose motor
    /// drives it to `thrust` (N) short of `min_loss` of it: its propeller's spin at that
    /// thrust less its spin at the thrust left, over the radius and the mass. Infinite where
    /// the rotors' spin or radius is not modelled: no change rules a touch out.
    pub fn touch_change(&self, thrust: f64) -> f64 {
        let k = self.momentum_per_sqrt_thrust;
        let r = self.radius;
        let spin_lost = k * thrust.max(0.0).sqrt() * (1.0 - (1.0 - self.cfg.min_loss).sqrt());
        if k > 0.0 && r > 0.0 {
            spin_lost / (r * self.mass)
        } else {
            f64::INFINITY
        }
    }

    /// An accelerometer sample (specific force in the body frame, m/s²) at `t`.
    pub fn on_accel(&mut self, t: f64, accel_body: &Vector3<f64>) {
        if self.confirmed.is_none()
            && let Some(touch) = &mut self.touch
        {
            touch.on_sample(t, accel_body);
        }
    }

    /// Whether the ground may be touching the airframe from now on (its centre within its
    /// reach of the ground). The ground's push on a foot, an arm or a rotor is a torque the
    /// model does not have, as a contact's is, but it can last: while it may be there, the
    /// steps say nothing of any rotor (the window still fills), so that no rotor is named or
    /// confirmed on the ground's torque (see the module's "The ground").
    pub fn near_ground(&mut self, near: bool) {
        self.near_ground = near;
    }

    /// One rate-loop step at `t`: the body rate the loop used and the rotor thrusts it
    /// commanded (N).
    pub fn update(&mut self, t: f64, omega: &Vector3<f64>, commands: &[f64; 4]) {
        if self.confirmed.is_some() {
            return;
        }
        let dt = self.last_t.map_or(0.0, |t0| t - t0);
        self.last_t = Some(t);
        // The thrusts the motors deliver by now, by their first-order lag.
        let modelled = match self.modelled {
            None => *commands,
            Some(m) => {
                if dt.to_bits() != self.lag.0.to_bits() {
                    self.lag = (dt, 1.0 - (-dt / self.tau).exp());
                }
                let a = self.lag.1;
                std::array::from_fn(|i| m[i] + a * (commands[i] - m[i]))
            }
        };
        self.modelled = Some(modelled);
        if let Some(touch) = &mut self.touch {
            touch.modelled = Some(modelled.iter().sum::<f64>() / self.mass);
        }
        let rotor_torque: Vector2<f64> = (0..4).map(|i| self.arms[i] * modelled[i]).sum();
        let j = self.inertia;
        let jw = j.component_mul(omega);
        // The spinning rotors' angular momentum turns with the airframe: their torque on it is
        // -ω × h ẑ, as large as a rotor's own in a tumble once the rotors spin unequally.
        let spins: [f64; 4] =
            std::array::from_fn(|i| self.momentum[i] * modelled[i].max(0.0).sqrt());
        let h: f64 = spins.iter().sum();
        let gyro = omega.cross(&jw) + Vector3::new(omega.y * h, -omega.x * h, 0.0);
        // τ_rotors - ω × h ẑ = J ω̇ + ω × Jω: keep the part that does not need ω̇.
        let known = rotor_torque - Vector2::new(gyro.x, gyro.y);
        // About yaw: the propellers' drag torques, each against its spin.
        let yaw: f64 = (0..4)
            .map(|i| -self.spin[i] * self.yaw_moment * modelled[i])
            .sum::<f64>()
            - gyro.z;
        // A rotor that stops (a blade gone, a motor failed) takes its thrust and its spin:
        // the torque the airframe then misses is its thrust's, less the gyroscopic torque of
        // its spin.
        // (The spin's part is kept apart too: a rotor short of thrust is short of less spin.)
        let spin_part: [Vector2<f64>; 4] =
            std::array::from_fn(|i| Vector2::new(omega.y, -omega.x) * spins[i]);
        let signature: [Vector2<f64>; 4] =
            std::array::from_fn(|i| spin_part[i] - self.arms[i] * modelled[i]);
        self.history
            .push_back((t, *omega, known, yaw, signature, spin_part));
        while self
            .history
            .front()
            .is_some_and(|(t0, ..)| t - t0 > self.cfg.window_s + 1e-9)
        {
            self.history.pop_front();
        }
        let (Some(first), Some(last)) = (self.history.front(), self.history.back()) else {
            return;
        };
        let span = last.0 - first.0;
        // This step's signatures (the window's are averaged below).
        let now = last.4;
        if span < 0.5 * self.cfg.window_s {
            return;
        }
        let alpha = (last.1 - first.1) / span;
        let n = self.history.len() as f64;
        // The window's sums in one pass (each in the order of the steps).
        let (mut known_sum, mut yaw_sum, mut signature_sum) =
            (Vector2::zeros(), 0.0, [Vector2::zeros(); 4]);
        for h in &self.history {
            known_sum += h.2;
            yaw_sum += h.3;
            for (sum, s) in signature_sum.iter_mut().zip(&h.4) {
                *sum += s;
            }
        }
        let mean_known: Vector2<f64> = known_sum / n;
        let signatures = signature_sum.map(|s| s / n);
        // Residual: what the airframe felt less what the rotors should have given it.
        let felt = Vector2::new(j.x * alpha.x, j.y * alpha.y);
        let r = felt - mean_known;
        let r_yaw = j.z * alpha.z - yaw_sum / n;
        // A rotor whose stopping would leave little missing (asked for little, idling on the
        // ground or in a hard manoeuvre, or its thrust's torque and its spin's gyroscopic
        // torque cancelling in a tumble) cannot show a loss: its step is inconclusive, and
        // what is missing is then the ground's, the air's or a contact's torque. What counts
        // is the signature, not the thrust asked: in a tumble a rotor asked for little still
        // leaves its spin's gyroscopic torque missing when it stops. It must be large at this
        // step and over the window: a rotor asked for little from now on says nothing, though
        // the window still holds the steps that asked it for more.
        let floor = MIN_ASKED * self.hover;
        let mut fits: [Option<(f64, f64)>; 4] = std::array::from_fn(|i| {
            // Near the ground no step says anything of any rotor.
            if self.near_ground {
                return None;
            }
            let d = signatures[i];
            let d2 = d.norm_squared();
            let least = floor * self.arms[i].norm();
            if d2.sqrt() < least || now[i].norm() < least || d2 <= 0.0 {
                return None;
            }
            let lost = r.dot(&d) / d2;
            let cos = r.dot(&d) / (r.norm() * d2.sqrt()).max(1e-300);
            Some((lost, cos))
        });
        let mut unloaded = self.unloaded_fits(
            self.reaction.map_or(f64::INFINITY, |r| r.0),
            &fits,
            r_yaw,
            &modelled,
        );
        // A step of the streak may fit less than the path's loss, down to naming's: the
        // streak's mean must reach it (one step's fit is noisier than the model's errors).
        let loose = self.unloaded_fits(self.cfg.min_loss, &fits, r_yaw, &modelled);
        self.discount_declared(t, &signatures, &mut fits);
        if !self.near_ground {
            self.apply_split(r, r_yaw, &signatures, &modelled, &mut fits, &mut unloaded);
        }
        let streak: [bool; 4] = std::array::from_fn(|i| unloaded[i] || loose[i]);
        self.judge(t, &fits, &streak, &modelled);
    }

    /// Which rotors' fits find at least `least` of the signature missing with no motor's
    /// reaction felt in the yaw residual `r_yaw`. A rotor that lost its thrust with its blade
    /// leaves its drag torque missing: `s_i r_z = k_m T_i loss`. One stalled and driven back
    /// by its motor also yaws the airframe against its spin with the motor's torque, which is
    /// at least twice the reaction path's tolerance while it is that short. None without the
    /// path.
    fn unloaded_fits(
        &self,
        least: f64,
        fits: &[Option<(f64, f64)>; 4],
        r_yaw: f64,
        modelled: &[f64; 4],
    ) -> [bool; 4] {
        std::array::from_fn(|i| {
            self.reaction.is_some_and(|(_, half)| {
                fits[i].is_some_and(|(lost, _)| {
                    lost >= least
                        && self.spin[i] * r_yaw > self.yaw_moment * modelled[i] * lost - half
                })
            })
        })
    }

    /// What a step says of the declared rotor, before it is judged: a step that does not
    /// explain the residual counts against it only where it asks the rotor for its hover share
    /// at least (under that, its thrust's torque and its spin's gyroscopic torque can cancel in
    /// a tumble and leave a gone rotor's residual near nothing), and a declaration still
    /// unconfirmed twice the hold after its rotor first explained the residual is withdrawn
    /// (its own steps have not supported it since: the first of them after the hold confirms
    /// it).
    fn discount_declared(
        &mut self,
        t: f64,
        signatures: &[Vector2<f64>; 4],
        fits: &mut [Option<(f64, f64)>; 4],
    ) {
        let Some(f) = self.fault else {
            return;
        };
        let c = f.rotor;
        if fits[c].is_some_and(|fit| !self.explains(fit))
            && signatures[c].norm() < MIN_ASKED_TO_WITHDRAW * self.hover * self.arms[c].norm()
        {
            fits[c] = None;
        }
        if self
            .candidate
            .is_some_and(|cand| t - cand.1 > 2.0 * self.cfg.respond_after_s)
        {
            self.withdraw();
        }
    }

    /// The quiet path's tests at `t` for the candidate that first explained the residual at
    /// `since`, its smallest modelled thrust `thrust`: its quiet persistence held, no window's
    /// push as large as a touch that could take that rotor's missing spin from the horizon
    /// before `since` on, no contact beginning over its own steps, and the thrust short on
    /// body z. (Without the rotors' spin in the model the bound is infinite: nothing rules a
    /// touch out, and the path never answers.)
    fn rules_out_a_touch(&self, since: f64, t: f64, thrust: f64) -> bool {
        let (Some(q), Some(tt)) = (self.cfg.quiet, self.touch.as_ref()) else {
            return false;
        };
        let bound = self.touch_change(thrust);
        let first = since - self.cfg.window_s;
        // The record keeps only the means a rotor asked for the floor can be held to.
        thrust >= MIN_ASKED * self.hover
            && bound.is_finite()
            && t - since >= q.persistence_s - 1e-9
            && tt.quiet(since - q.horizon_s, t, bound / tt.window)
            && tt.mean_push(first, t) < q.contact_mps2
            && tt.shortfall_rise(first, t, tt.window)
                >= 0.5 * self.cfg.min_loss * thrust / self.mass
    }
}

#[cfg(test)]
mod tests;
