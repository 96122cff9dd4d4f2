//! Flights' worlds stepped together: one rapier pipeline integrates all their bodies.

use rapier3d::prelude::*;

use super::{World, pipeline};

/// Several worlds' bodies integrated by one rapier pipeline, stepped together.
///
/// rapier's step has a fixed cost (the island solver's set-up and buffers, the broad phase)
/// that a world with one free body pays alone; here the worlds share it. The bodies do not
/// interact (there are no colliders or joints), and rapier integrates each one as in a world of
/// its own: a world's states are the same, bit for bit, in a lockstep or alone (tested). A step
/// is [`World::apply`] for every world in it, [`Lockstep::step`], then [`World::advance`] for
/// every one.
pub struct Lockstep {
    pub(super) phys: PhysicsWorld,
    dt: f64,
}

impl Lockstep {
    /// An empty lockstep for worlds stepped at `dt` (s).
    pub fn new(dt: f64) -> Self {
        Self {
            phys: pipeline(dt),
            dt,
        }
    }

    /// Step (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Bodies in the lockstep.
    pub fn len(&self) -> usize {
        self.phys.bodies.len()
    }

    /// Whether no world is in the lockstep.
    pub fn is_empty(&self) -> bool {
        self.phys.bodies.is_empty()
    }

    /// Move `world`'s body into the lockstep; `false` (and the world stays alone) when it is
    /// stepped at another dt or is in a lockstep already.
    pub fn join(&mut self, world: &mut World) -> bool {
        if world.dt.to_bits() != self.dt.to_bits() {
            return false;
        }
        let Some(mut own) = world.own.take() else {
            return false;
        };
        let rb = own
            .remove_body(world.body)
            .expect("a world's own pipeline holds its body");
        world.body = self.phys.insert_body(rb);
        true
    }

    /// Move `world`'s body out of the lockstep into a pipeline of its own again.
    ///
    /// # Panics
    /// If the world is not in a lockstep.
    pub fn leave(&mut self, world: &mut World) {
        assert!(world.own.is_none(), "the world is not in a lockstep");
        self.unpark(world);
        let rb = self
            .phys
            .remove_body(world.body)
            .expect("the world's body is in this lockstep");
        let mut own = pipeline(world.dt);
        world.body = own.insert_body(rb);
        world.own = Some(Box::new(own));
    }

    /// Take `world`'s body out of the pipeline until [`Lockstep::unpark`]: it does not move
    /// in the steps between (a world that does not step this time). Nothing if it is parked or
    /// not in a lockstep.
    pub fn park(&mut self, world: &mut World) {
        if world.own.is_none() && world.parked.is_none() {
            world.parked = self.phys.remove_body(world.body);
        }
    }

    /// Put a parked body back, as it was.
    pub fn unpark(&mut self, world: &mut World) {
        if let Some(rb) = world.parked.take() {
            world.body = self.phys.insert_body(rb);
        }
    }

    /// Integrate every body in the lockstep one step.
    pub fn step(&mut self) {
        self.phys.step();
    }
}
