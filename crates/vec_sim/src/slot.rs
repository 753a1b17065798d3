//! [`Slot`]: one simulation of a batch and gymnasium's next-step autoreset.

use terrain_sim::{Action, Event, Sim, SimSnapshot};

/// One simulation of the batch, with what it needs to start its episode again.
pub struct Slot {
    /// The simulation.
    pub sim: Sim,
    /// The simulation as it was built: restoring it starts the episode again, exactly
    /// as rebuilding would.
    start: SimSnapshot,
    /// The last step ended the episode, so the next one resets instead.
    ended: bool,
    /// Left out of batched steps and observations until rebuilt ([`Slot::pause`]).
    pub paused: bool,
}

impl Slot {
    /// A slot around a freshly built simulation.
    pub fn new(sim: Sim) -> Self {
        Self {
            start: sim.snapshot(),
            sim,
            ended: false,
            paused: false,
        }
    }

    /// Steps with `action`, or, where the last step ended the episode (success, rollover,
    /// stuck or timeout), starts it again instead, ignoring the action: the event then
    /// reads [`Event::Running`].
    pub fn advance(&mut self, action: Action) -> terrain_sim::Result<Event> {
        let event = if self.ended {
            self.sim.restore(&self.start);
            Event::Running
        } else {
            self.sim.step(action)?
        };
        self.ended = ends_episode(event);
        Ok(event)
    }

    /// Leaves the simulation out of every batched step and observation: it neither moves
    /// nor costs anything until the slot is set again.
    pub fn pause(&mut self) {
        self.paused = true;
    }

    /// Returns to a snapshot of this simulation; whether the next step resets follows
    /// the snapshot's last event.
    pub fn restore(&mut self, snapshot: &SimSnapshot) {
        self.sim.restore(snapshot);
        self.ended = ends_episode(self.sim.last_event());
    }
}

/// Whether an episode ends at a step with this event (terminated or truncated).
pub fn ends_episode(event: Event) -> bool {
    event.is_terminal() || event == Event::Timeout
}
