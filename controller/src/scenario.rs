//! The paper's docking scenarios (SPEC §9) and the runner: the plant is the
//! nominal model plus the Case II current force, stepped with RK4 at the
//! control period; the controller sees it through its feedback channel.

use crate::docking::{ControllerKind, ControllerSettings, DockingController};
use crate::error::{self, ConfigError, Error};
use crate::feedback::DockState;
use crate::frames::ned_to_body;
use crate::link::{LinkSettings, LinkStats, LinkedSensor};
use crate::metrics::{Metrics, RunFacts, TickRecord};
use crate::model::{State, Uuv};
use crate::planner::DockMotion;
use crate::thrusters::Wrench;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// A docking scenario: initial conditions, disturbance, duration and the controller settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// Case number reported in summaries (1: no disturbance, 2: current) (default 1).
    pub case: u8,
    /// Simulated time, s (default 20), in [0.01, 86400]: a whole number of ticks
    /// `controller.nmpc.dt`, from one to `MAX_STEPS`.
    pub duration: f64,
    /// UUV initial state `[x, y, z, psi, u, v, w, r]` (default 0); positions within 1e4 m,
    /// heading within 100 rad, velocities within 10 m/s and 10 rad/s.
    pub uuv0: [f64; 8],
    /// Motion of the dock origin O (default: pose [8, 4, 3, pi/3], body velocity [0.5, 0]).
    pub dock: DockMotion,
    /// Constant current force on the plant along the NED axes, N (Case II: [100, 100, 100]).
    pub current_force: [f64; 3],
    /// Constant disturbance yaw moment on the plant, N m (default 0).
    pub current_moment: f64,
    /// Controller settings (defaults: the paper's).
    pub controller: ControllerSettings,
    /// The acoustic link from the sensors to the controller (default: ideal).
    pub link: LinkSettings,
}

/// Longest run accepted, in ticks (one simulated hour at 100 Hz is 360,000).
pub const MAX_STEPS: usize = 1_000_000;

/// The count `k >= 1` with `span = k dt`, to 1e-9 relative (the rounding of the
/// division), or `None`: a run's duration and an FMU communication step must be
/// whole ticks.
pub fn whole_ticks(span: f64, dt: f64) -> Option<f64> {
    let ratio = span / dt;
    let k = ratio.round();
    (k >= 1.0 && (ratio - k).abs() <= 1e-9 * k).then_some(k)
}

impl Default for Scenario {
    fn default() -> Self {
        Self {
            case: 1,
            duration: 20.0,
            uuv0: [0.0; 8],
            dock: DockMotion::default(),
            current_force: [0.0; 3],
            current_moment: 0.0,
            controller: ControllerSettings::default(),
            link: LinkSettings::default(),
        }
    }
}

impl Scenario {
    /// The paper's Case I or Case II.
    pub fn case(n: u8) -> Result<Self, ConfigError> {
        match n {
            1 => Ok(Self::default()),
            2 => Ok(Self {
                case: 2,
                current_force: [100.0, 100.0, 100.0],
                ..Self::default()
            }),
            _ => Err(ConfigError::new("case", format!("must be 1 or 2, got {n}"))),
        }
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
        if !(1..=2).contains(&self.case) {
            return Err(ConfigError::new(
                "case",
                format!("must be 1 or 2, got {}", self.case),
            ));
        }
        error::in_range("duration", self.duration, 0.01, 86_400.0)?;
        // The period first: the step count below divides by it.
        self.controller
            .validate()
            .map_err(|e| e.within("controller"))?;
        let steps = self.duration / self.dt();
        let problem = match whole_ticks(self.duration, self.dt()) {
            None if steps < 0.5 => Some("less than one tick".to_string()),
            None => Some(format!("not a whole number of ticks ({steps})")),
            Some(k) if k > MAX_STEPS as f64 => Some(format!(
                "{k:.0} ticks; at most {MAX_STEPS} (the run keeps a log of every tick)"
            )),
            Some(_) => None,
        };
        if let Some(problem) = problem {
            return Err(ConfigError::new(
                "duration",
                format!(
                    "must be k * controller.nmpc.dt = k * {} s with k in [1, {MAX_STEPS}]; \
                     {} s is {problem}",
                    self.dt(),
                    self.duration
                ),
            ));
        }
        // Positions within 10 km, headings within the quantizer's 100 rad, speeds
        // within its 10 m/s and 10 rad/s.
        let bounds = [1e4, 1e4, 1e4, 100.0, 10.0, 10.0, 10.0, 10.0];
        for (i, (&v, &b)) in self.uuv0.iter().zip(&bounds).enumerate() {
            error::in_range(&format!("uuv0[{i}]"), v, -b, b)?;
        }
        for (i, &v) in self.current_force.iter().enumerate() {
            error::in_range(&format!("current_force[{i}]"), v, -1e4, 1e4)?;
        }
        error::in_range("current_moment", self.current_moment, -1e4, 1e4)?;
        self.dock.validate().map_err(|e| e.within("dock"))?;
        self.link.validate().map_err(|e| e.within("link"))
    }

    pub fn dt(&self) -> f64 {
        self.controller.nmpc.dt
    }

    pub fn steps(&self) -> usize {
        (self.duration / self.dt()).round() as usize
    }

    /// The plant's body-frame disturbance at state `x`.
    pub fn disturbance(&self, x: &State) -> Wrench {
        let f = ned_to_body(x[3], &Vector3::from(self.current_force));
        Wrench::new(f.x, f.y, f.z, self.current_moment)
    }

    /// Dock state at time `t`.
    pub fn dock_state(&self, t: f64) -> DockState {
        DockState {
            pose: self.dock.pose_at(t),
            u: self.dock.u,
            v: self.dock.v,
        }
    }

    /// Run one controller, with the configured feedback or (`exact = true`) the exact
    /// state; through the configured link unless it is ideal.
    pub fn run(&self, kind: ControllerKind, exact: bool) -> Result<Run, Error> {
        if !self.link.is_ideal() {
            return self.run_linked(kind, exact);
        }
        self.validate()?;
        let mut settings = self.controller.clone();
        if exact {
            settings.feedback.quantize = false;
        }
        let x0 = State::from(self.uuv0);
        let mut ctrl = DockingController::new(kind, &settings, &x0, &self.dock)?;
        let plant: Uuv = settings.uuv()?;
        let dt = self.dt();
        let steps = self.steps();
        let mut log = Vec::with_capacity(steps);
        let mut x = x0;
        for k in 0..steps {
            let t = k as f64 * dt;
            let out = ctrl.step(t, &x, &self.dock_state(t));
            log.push(tick_record(t, x, &out));
            x = plant.rk4(&x, &out.thrust, &self.disturbance(&x), dt);
        }
        let feedback = if settings.feedback.quantize {
            format!("quantized {}", settings.feedback.frame.as_str())
        } else {
            "exact".to_string()
        };
        let sent = (ctrl.transmissions(), ctrl.transmitted_bits());
        let metrics = self.metrics(&log, &ctrl, &plant, x, feedback, sent);
        Ok(Run {
            kind,
            exact,
            log,
            metrics,
            link: None,
        })
    }

    /// Run one controller behind the link (`crate::link`), even an ideal one: the
    /// sensor side quantizes (or not, with `exact`) and sends; the controller gets
    /// the newest delivered state, with its own quantizer off (the state arrives
    /// quantized), or a lost sample when nothing arrived. Transmissions and bits
    /// in the metrics are the link's.
    pub fn run_linked(&self, kind: ControllerKind, exact: bool) -> Result<Run, Error> {
        self.validate()?;
        let mut sensor = self.controller.feedback.clone();
        if exact {
            sensor.quantize = false;
        }
        let mut settings = self.controller.clone();
        settings.feedback.quantize = false;
        let dt = self.dt();
        let mut link =
            LinkedSensor::new(self.link.clone(), &sensor, dt).map_err(|e| e.within("link"))?;
        let x0 = State::from(self.uuv0);
        let mut ctrl = DockingController::new(kind, &settings, &x0, &self.dock)?;
        // The plant is the nominal model here, so it also serves the latency
        // compensation (which only the controller side would know).
        let plant: Uuv = settings.uuv()?;
        let steps = self.steps();
        let mut log = Vec::with_capacity(steps);
        let mut x = x0;
        for k in 0..steps {
            let t = k as f64 * dt;
            let dock = self.dock_state(t);
            let x_meas = link.sample(&x, &dock, &ctrl.plan().reference(t), &plant);
            let out = ctrl.step(t, &x_meas, &dock);
            link.record(&out.thrust);
            log.push(tick_record(t, x, &out));
            x = plant.rk4(&x, &out.thrust, &self.disturbance(&x), dt);
        }
        let feedback = if sensor.quantize {
            format!("quantized {} via link", sensor.frame.as_str())
        } else {
            "exact via link".to_string()
        };
        let stats = *link.stats();
        let sent = (stats.channel_updates, stats.bits_sent);
        let metrics = self.metrics(&log, &ctrl, &plant, x, feedback, sent);
        Ok(Run {
            kind,
            exact,
            log,
            metrics,
            link: Some(stats),
        })
    }

    /// The metrics of a finished run (both runners): `sent` is (channel updates,
    /// bits) transmitted, the controller's or the link's.
    fn metrics(
        &self,
        log: &[TickRecord],
        ctrl: &DockingController,
        plant: &Uuv,
        x_end: State,
        feedback: String,
        sent: (u64, u64),
    ) -> Metrics {
        let dt = self.dt();
        let c = &self.controller;
        Metrics::compute(
            log,
            &RunFacts {
                feedback,
                stats: ctrl.stats(),
                transmissions: sent.0,
                transmitted_bits: sent.1,
                dt,
                u_max: plant.thrusters().u_max(),
                min_interval: c.trigger.gamma * c.nmpc.horizon as f64 * dt,
                x_end,
                x_d_end: ctrl.plan().reference(self.steps() as f64 * dt),
            },
        )
    }
}

/// The log row of one tick: the true state at `t` and what the controller did.
fn tick_record(t: f64, x: State, out: &crate::docking::TickOutput) -> TickRecord {
    TickRecord {
        t,
        x,
        x_d: out.x_d,
        thrust: out.thrust,
        tau: out.tau,
        triggered: out.triggered(),
        local_mode: out.local_mode,
        x_q: out.x_q,
    }
}

/// A finished run: its log and metrics.
pub struct Run {
    pub kind: ControllerKind,
    pub exact: bool,
    pub log: Vec<TickRecord>,
    pub metrics: Metrics,
    /// Link counters, for a run through the link.
    pub link: Option<LinkStats>,
}

impl Run {
    /// Row name in summaries: `etqmpc`, or `mpc_exact` for exact feedback.
    pub fn label(&self) -> String {
        if self.exact {
            format!("{}_exact", self.kind.as_str())
        } else {
            self.kind.as_str().to_string()
        }
    }

    /// The log as CSV: time, X, X_d, U, tau, triggered, X_q. Numbers are written
    /// with Rust's shortest round-trip formatting, so equal runs give equal bytes.
    pub fn csv(&self) -> String {
        use std::fmt::Write;
        let names = crate::model::STATE_NAMES;
        let mut s = String::from("t");
        for p in ["", "ref_"] {
            for n in names {
                let _ = write!(s, ",{p}{n}");
            }
        }
        for i in 1..=6 {
            let _ = write!(s, ",u{i}");
        }
        s.push_str(",tau_X,tau_Y,tau_Z,tau_N,triggered,local_mode");
        for n in names {
            let _ = write!(s, ",q_{n}");
        }
        s.push('\n');
        for r in &self.log {
            let _ = write!(s, "{}", r.t);
            for v in
                r.x.iter()
                    .chain(r.x_d.iter())
                    .chain(r.thrust.iter())
                    .chain(r.tau.iter())
            {
                let _ = write!(s, ",{v}");
            }
            let _ = write!(s, ",{},{}", r.triggered as u8, r.local_mode as u8);
            for v in r.x_q.iter() {
                let _ = write!(s, ",{v}");
            }
            s.push('\n');
        }
        s
    }
}

/// Apply `f` to every item on all available cores; results keep the input order.
/// Runs are independent and deterministic, so the order of execution does not
/// change any result.
pub fn parallel_map<T: Sync, R: Send>(items: &[T], f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    let threads = std::thread::available_parallelism()
        .map_or(2, |n| n.get())
        .max(1);
    let next = std::sync::atomic::AtomicUsize::new(0);
    let mut slots: Vec<Option<R>> = (0..items.len()).map(|_| None).collect();
    let results = std::sync::Mutex::new(&mut slots);
    std::thread::scope(|scope| {
        for _ in 0..threads.min(items.len()) {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                if i >= items.len() {
                    break;
                }
                let r = f(&items[i]);
                results.lock().unwrap_or_else(|p| p.into_inner())[i] = Some(r);
            });
        }
    });
    slots
        .into_iter()
        .map(|r| r.expect("every item ran"))
        .collect()
}
