//! # ffsim — the servo-bus simulator
//!
//! Stands in for the hand's drives: publishes `BusFeedback` on `<prefix>/bus/feedback` every
//! bus cycle and applies the latest `BusCommand`, as a driver of the real EtherCAT/CAN bus
//! would. Inside: the motors' torque limits through the gears of §2.1, joint friction with a
//! static band (the hyperstatic friction the estimator of §4 lives with), encoders, seeded
//! noise, link dynamics from the URDF masses, urethane pads against the object's mesh (parry)
//! with stick–slip friction, the object as a rigid body on its seat, the arm's scripted motion
//! (lift, rotate, bank) and fault injection. Ground truth goes to `<prefix>/sim/truth`.
//!
//! | module | what |
//! |---|---|
//! | [`world`] | ffsim's own physics |
//! | [`mujoco`] | MuJoCo's physics, in a Python child process |
//! | [`physics`] | the physics under the bus: one of the two |
//! | [`sim`] | bus cycles, sensors, faults, scenario: the deterministic core |
//! | [`scenario`] | the arm's motion as gravity in Σh and the seat offset |
//! | [`faults`] | fault injection |
//! | [`config`] | `config/ffsim.toml` |
//! | [`run`] | the process: real-time or lockstep bus over iceoryx2 |
//! | [`cli`] | the command line (`ffsim`, `ffd sim`) |

pub mod cli;
pub mod config;
pub mod edge;
pub mod faults;
pub mod mujoco;
pub mod physics;
pub mod run;
pub mod scenario;
pub mod sim;
mod surface;
pub mod world;

pub use config::{BusMode, ConfigError, MujocoConfig, PhysicsKind, SimConfig, WorldConfig};
pub use scenario::Scenario;
pub use sim::{Fate, SimError, Simulator};
pub use world::World;
