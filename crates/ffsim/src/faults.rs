//! Fault injection: dropped feedback, latency spikes, a frozen encoder, a dead motor, a stalled
//! bus — from the configuration, the command line or the sim control service.

use ffipc::fault_kind;

use crate::config::FaultConfig;

/// One fault and when it is active.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fault {
    /// [`fault_kind`] code.
    pub kind: u32,
    /// Start, bus time s.
    pub at_s: f64,
    /// Length, s (0: forever).
    pub duration_s: f64,
    /// Axis (encoder, motor).
    pub axis: usize,
    /// Probability or delay in ms.
    pub value: f64,
}

/// The kind's code for its configuration name.
pub fn kind_code(name: &str) -> Option<u32> {
    Some(match name {
        "drop_feedback" => fault_kind::DROP_FEEDBACK,
        "latency_spike" => fault_kind::LATENCY_SPIKE,
        "frozen_encoder" => fault_kind::FROZEN_ENCODER,
        "dead_motor" => fault_kind::DEAD_MOTOR,
        "stalled_bus" => fault_kind::STALLED_BUS,
        _ => return None,
    })
}

impl Fault {
    /// A fault from its configuration.
    pub fn from_config(c: &FaultConfig) -> Result<Self, String> {
        let kind = kind_code(&c.kind).ok_or_else(|| {
            format!(
                "fault.kind = {:?}: expected drop_feedback, latency_spike, frozen_encoder, dead_motor or stalled_bus",
                c.kind
            )
        })?;
        Self::new(kind, c.at_s, c.duration_s, c.axis, c.value)
    }

    /// A checked fault.
    pub fn new(
        kind: u32,
        at_s: f64,
        duration_s: f64,
        axis: u32,
        value: f64,
    ) -> Result<Self, String> {
        if !(at_s.is_finite() && at_s >= 0.0 && duration_s.is_finite() && duration_s >= 0.0) {
            return Err("fault: at_s and duration_s must be finite and ≥ 0".into());
        }
        if axis as usize >= ffipc::AXES {
            return Err(format!("fault.axis = {axis} is outside 0..18"));
        }
        match kind {
            fault_kind::DROP_FEEDBACK if !(0.0..=1.0).contains(&value) => {
                return Err(format!(
                    "fault.value = {value}: a drop probability is 0..=1"
                ));
            }
            fault_kind::LATENCY_SPIKE if !(value.is_finite() && value > 0.0 && value <= 1000.0) => {
                return Err(format!("fault.value = {value}: a delay is 0..=1000 ms"));
            }
            _ => {}
        }
        Ok(Self {
            kind,
            at_s,
            duration_s,
            axis: axis as usize,
            value,
        })
    }

    /// Parses the command line's `kind,at=S,duration=S,axis=N,value=V` (all but kind optional).
    pub fn parse(spec: &str) -> Result<Self, String> {
        let mut parts = spec.split(',');
        let kind_name = parts.next().unwrap_or("");
        let mut c = FaultConfig {
            kind: kind_name.trim().to_string(),
            at_s: 0.0,
            duration_s: 0.0,
            axis: 0,
            value: 0.0,
        };
        for p in parts {
            let (k, v) = p
                .split_once('=')
                .ok_or_else(|| format!("--fault {spec:?}: {p:?} is not key=value"))?;
            let num = |v: &str| -> Result<f64, String> {
                v.trim()
                    .parse::<f64>()
                    .map_err(|_| format!("--fault {spec:?}: {k} = {v:?} is not a number"))
            };
            match k.trim() {
                "at" => c.at_s = num(v)?,
                "duration" => c.duration_s = num(v)?,
                "axis" => {
                    c.axis = v.trim().parse().map_err(|_| {
                        format!("--fault {spec:?}: axis = {v:?} is not an axis number")
                    })?
                }
                "value" => c.value = num(v)?,
                other => {
                    return Err(format!(
                        "--fault {spec:?}: unknown key {other:?} (at, duration, axis, value)"
                    ));
                }
            }
        }
        Self::from_config(&c)
    }

    /// True at bus time `t_s`.
    pub fn active(&self, t_s: f64) -> bool {
        t_s >= self.at_s && (self.duration_s == 0.0 || t_s < self.at_s + self.duration_s)
    }
}

/// The faults in force, looked up each cycle.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Faults {
    list: Vec<Fault>,
}

impl Faults {
    /// From a list.
    pub fn new(list: Vec<Fault>) -> Self {
        Self { list }
    }

    /// Adds one.
    pub fn push(&mut self, f: Fault) {
        self.list.push(f);
    }

    /// Removes all.
    pub fn clear(&mut self) {
        self.list.clear();
    }

    fn any(&self, t_s: f64, kind: u32) -> impl Iterator<Item = &Fault> {
        self.list
            .iter()
            .filter(move |f| f.kind == kind && f.active(t_s))
    }

    /// Drop probability at `t_s` (the largest active).
    pub fn drop_probability(&self, t_s: f64) -> f64 {
        self.any(t_s, fault_kind::DROP_FEEDBACK)
            .map(|f| f.value)
            .fold(0.0, f64::max)
    }

    /// Extra feedback delay at `t_s`, ms.
    pub fn delay_ms(&self, t_s: f64) -> f64 {
        self.any(t_s, fault_kind::LATENCY_SPIKE)
            .map(|f| f.value)
            .fold(0.0, f64::max)
    }

    /// True if axis `a`'s encoder is frozen at `t_s`.
    pub fn encoder_frozen(&self, t_s: f64, a: usize) -> bool {
        self.any(t_s, fault_kind::FROZEN_ENCODER)
            .any(|f| f.axis == a)
    }

    /// True if axis `a`'s motor is dead at `t_s`.
    pub fn motor_dead(&self, t_s: f64, a: usize) -> bool {
        self.any(t_s, fault_kind::DEAD_MOTOR).any(|f| f.axis == a)
    }

    /// True if the bus is stalled at `t_s`.
    pub fn stalled(&self, t_s: f64) -> bool {
        self.any(t_s, fault_kind::STALLED_BUS).next().is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_refuses_fault_specs() {
        let f = Fault::parse("dead_motor,at=2.5,axis=3").unwrap();
        assert_eq!((f.kind, f.at_s, f.axis), (fault_kind::DEAD_MOTOR, 2.5, 3));
        assert!(f.active(2.5) && f.active(100.0) && !f.active(2.0));
        let f = Fault::parse("stalled_bus,at=1,duration=0.5").unwrap();
        assert!(f.active(1.2) && !f.active(1.5));
        assert!(
            Fault::parse("melted_motor")
                .unwrap_err()
                .contains("fault.kind")
        );
        assert!(
            Fault::parse("dead_motor,axis=18")
                .unwrap_err()
                .contains("0..18")
        );
        assert!(
            Fault::parse("drop_feedback,value=2")
                .unwrap_err()
                .contains("probability")
        );
        assert!(
            Fault::parse("dead_motor,colour=red")
                .unwrap_err()
                .contains("unknown key")
        );
        assert!(
            Fault::parse("dead_motor,at")
                .unwrap_err()
                .contains("key=value")
        );
    }
}
