//! A deterministic network in simulated time: one ground-station machine (an
//! [`crate::link::Endpoint`] or a bare [`crate::link::Transfer`]) and any number of
//! [`SimVehicle`]s, joined by a link with a fixed delay, seeded random faults and an
//! optional hand-written fault schedule. No sockets, no sleeping: the clock jumps to
//! the next thing that happens, so a 10 s timeout takes microseconds and every run
//! gives the same result.
//!
//! Everything the ground sends reaches every vehicle (they filter by target, as on a
//! shared radio link); everything a vehicle sends reaches the ground.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega::MavMessage;

use super::faults::{FaultConfig, Faults};
use super::vehicle::SimVehicle;
use crate::link::{Machine, Peer};

/// Which way a message travels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// Ground station to vehicles.
    Up,
    /// Vehicle number `.0` (its index in [`SimNet::vehicles`]) to the ground station.
    Down(usize),
}

/// What a fault schedule does with one message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fate {
    Deliver,
    Drop,
    Duplicate,
}

type Schedule = Box<dyn FnMut(Direction, &MavMessage) -> Fate>;

/// The simulated network. See the module docs.
pub struct SimNet<G> {
    /// The simulated clock.
    pub now: Instant,
    /// The ground-station machine; may be replaced between runs.
    pub ground: G,
    /// Who the ground station is (the `from` of what it sends).
    pub ground_peer: Peer,
    pub vehicles: Vec<SimVehicle>,
    /// One-way delay of every message.
    pub delay: Duration,
    /// Vehicle `i` stops sending and answering at `dies_at[i]`.
    pub dies_at: Vec<Option<Instant>>,
    in_flight: BTreeMap<(Instant, u64), (Direction, MavMessage)>,
    counter: u64,
    up: Faults<MavMessage>,
    down: Faults<MavMessage>,
    schedule: Option<Schedule>,
}

impl<G: Machine> SimNet<G> {
    /// A network at `now` with `faults` in each direction (the downlink's seed is
    /// derived from the uplink's so the two differ) and a 20 ms delay.
    pub fn new(
        now: Instant,
        ground: G,
        ground_peer: Peer,
        vehicles: Vec<SimVehicle>,
        faults: FaultConfig,
    ) -> Self {
        let n = vehicles.len();
        SimNet {
            now,
            ground,
            ground_peer,
            vehicles,
            delay: Duration::from_millis(20),
            dies_at: vec![None; n],
            in_flight: BTreeMap::new(),
            counter: 0,
            up: Faults::new(faults),
            down: Faults::new(FaultConfig {
                seed: faults.seed.wrapping_add(1000),
                ..faults
            }),
            schedule: None,
        }
    }

    /// Decide by hand what happens to each message (before the random faults).
    pub fn set_schedule(&mut self, f: impl FnMut(Direction, &MavMessage) -> Fate + 'static) {
        self.schedule = Some(Box::new(f));
    }

    fn alive(&self, i: usize) -> bool {
        self.dies_at[i].is_none_or(|d| self.now < d)
    }

    /// Put `m` on the wire in direction `dir`.
    pub fn send(&mut self, dir: Direction, m: MavMessage) {
        let copies = match self.schedule.as_mut().map(|f| f(dir, &m)) {
            Some(Fate::Drop) => 0,
            Some(Fate::Duplicate) => 2,
            Some(Fate::Deliver) | None => 1,
        };
        for _ in 0..copies {
            let f = match dir {
                Direction::Up => &mut self.up,
                Direction::Down(_) => &mut self.down,
            };
            for d in f.pass(m.clone()) {
                self.counter += 1;
                self.in_flight
                    .insert((self.now + self.delay, self.counter), (dir, d));
            }
        }
    }

    /// Send what every machine has queued (a dead vehicle's messages are lost).
    pub fn flush(&mut self) {
        while let Some(m) = self.ground.poll_transmit() {
            self.send(Direction::Up, m);
        }
        for i in 0..self.vehicles.len() {
            let alive = self.alive(i);
            while let Some(m) = self.vehicles[i].poll_transmit() {
                if alive {
                    self.send(Direction::Down(i), m);
                }
            }
        }
    }

    /// When the next thing happens: a timer or a delivery.
    pub fn next_event(&self) -> Option<Instant> {
        let vehicles = (0..self.vehicles.len())
            .filter(|&i| self.alive(i))
            .filter_map(|i| self.vehicles[i].poll_timeout());
        let delivery = self.in_flight.keys().next().map(|k| k.0);
        self.ground
            .poll_timeout()
            .into_iter()
            .chain(vehicles)
            .chain(delivery)
            .min()
    }

    /// Advance the clock to the next event and process everything due then.
    /// False when nothing at all is pending.
    pub fn step(&mut self) -> bool {
        self.flush();
        let Some(next) = self.next_event() else {
            return false;
        };
        self.now = self.now.max(next);
        let now = self.now;
        for i in 0..self.vehicles.len() {
            if self.alive(i) && self.vehicles[i].poll_timeout().is_some_and(|t| t <= now) {
                self.vehicles[i].handle_timeout(now);
            }
        }
        while let Some((&key, _)) = self.in_flight.iter().next() {
            if key.0 > now {
                break;
            }
            let Some((dir, m)) = self.in_flight.remove(&key) else {
                break;
            };
            match dir {
                Direction::Up => {
                    for i in 0..self.vehicles.len() {
                        if self.alive(i) {
                            let from = self.ground_peer;
                            self.vehicles[i].handle(now, from, &m);
                        }
                    }
                }
                Direction::Down(i) => {
                    let from = self.vehicles[i].config().me;
                    self.ground.handle(now, from, &m);
                }
            }
        }
        if self.ground.poll_timeout().is_some_and(|t| t <= now) {
            self.ground.handle_timeout(now);
        }
        true
    }

    /// Step until `done(&mut ground)` says so, checked before every step. False when
    /// `limit` of simulated time passed first (the clock then stands at the limit,
    /// nothing later processed) or nothing was pending any more.
    pub fn run_until(&mut self, limit: Duration, mut done: impl FnMut(&mut G) -> bool) -> bool {
        let end = self.now + limit;
        loop {
            if done(&mut self.ground) {
                return true;
            }
            self.flush();
            match self.next_event() {
                Some(t) if t <= end => {
                    self.step();
                }
                Some(_) => {
                    self.now = end;
                    return false;
                }
                None => return false,
            }
        }
    }
}
