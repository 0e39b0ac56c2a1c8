//! A board of several axes: the converter board's 8 valve channels drive up to [`MAX_AXES`]
//! cylinders of two valves each, one encoder, two pressure sensors, a load cell and a lock per
//! axis, all run by one 1 kHz loop.
//!
//! Axis 0 is the emulator's own [`Emulator::firmware`] and [`Emulator::rig`] (so a board of one
//! axis is exactly what it was); axes 1 to 3 are [`Axis`] entries beside it, each a
//! [`Firmware`] of its own (its law, trajectory buffer, open-loop program and supervisor) over
//! its own simulated rig. In each control period every axis ticks, axis 0 first, on the same
//! tick count; then the stage's supervisor: when any axis has latched a fault, every axis
//! still running is stopped (valves vented from the next tick) and its lock engaged, in that
//! same period. The faulted axis keeps its fault until `clrf`; the locks the stage engaged stay
//! until the host releases them (`lock` 0).
//!
//! Requests are routed by their axis index (docs/PROTOCOL.md, "Boards of several axes"): one
//! for axis `k` goes to axis `k`'s firmware and is answered under `k`; an index the board does
//! not have gets [`pneubench_protocol::WireError::NoSuchAxis`] (0x50, 6), as on a one-axis
//! board. The board-wide requests act on every axis: `rate` (refused with `Busy` while any axis
//! runs), `strm` (every axis streams its own samples, each ASYNC `smpl` under its index) and
//! `abrt` (every axis aborted). Every request the board answers feeds every axis's watchdog. In
//! lockstep with synchronous streaming, a `smpl` of axis 0 runs the tick while any axis runs;
//! the other axes' `smpl` answer that tick's sample. After a fault such a board (like a board
//! of one axis) does not free-run to let its rigs settle while that host stays connected:
//! the period that latched the fault stays the latest, so every axis's sample of it reaches
//! the host whenever it asks, and the run is the same at every try; the rigs settle once the
//! host goes or streams asynchronously.

use crate::{Emulator, Pace, ResetError, reset_rig_of};
use pneubench_core::supervisor::FaultCode;
use pneubench_firmware::Firmware;
use pneubench_plant::SimulatedRig;
use pneubench_protocol::{BROADCAST, EVERY_AXIS, Frame, Framing, Request, WireError};
use pneubench_sim::Experiment;

/// Most axes of one board.
pub const MAX_AXES: usize = 4;

/// An axis of a board besides axis 0.
#[derive(Debug)]
pub struct Axis {
    /// Its firmware.
    pub firmware: Firmware,
    /// Its simulated rig.
    pub rig: SimulatedRig,
}

/// Why a board of several axes cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AxesError {
    /// Not 1 to [`MAX_AXES`] axes.
    #[error("a board has 1 to 4 axes (8 valve channels, two per axis), not {0}")]
    Count(usize),
    /// Axes whose control periods differ (one loop runs them all).
    #[error(
        "the axes of one board share its control period: axis 0 runs at {first_s} s, axis {axis} at {other_s} s ([run] control_rate_hz)"
    )]
    Period {
        /// Axis 0's period, s.
        first_s: f64,
        /// The first axis (0-based) that differs.
        axis: usize,
        /// Its period, s.
        other_s: f64,
    },
}

/// Where a request goes.
enum Route {
    /// Axis 0's firmware, as on a board of one axis.
    First,
    /// Axis `k >= 1`, `extra[k - 1]`.
    Extra(usize),
    /// Axis 0's firmware, then (if it succeeded) every other axis.
    Everyone(Box<Request>),
    /// `strt` of [`EVERY_AXIS`]: every axis starts in this period, or none does.
    StartAll,
}

impl Emulator {
    /// A board of one axis per experiment, axis 0 first, all at one control period.
    pub fn with_axes(
        experiments: &[&Experiment],
        framing: Framing,
        pace: Pace,
    ) -> Result<Self, AxesError> {
        let Some((first, rest)) = experiments.split_first() else {
            return Err(AxesError::Count(0));
        };
        if experiments.len() > MAX_AXES {
            return Err(AxesError::Count(experiments.len()));
        }
        let n = experiments.len() as u8;
        let mut board = Self::new(first, framing, pace);
        board.firmware.set_axis(0, n);
        let first_s = board.firmware.board.period_s;
        for (i, experiment) in rest.iter().enumerate() {
            let Emulator {
                mut firmware, rig, ..
            } = Self::new(experiment, framing, pace);
            if firmware.board.period_s != first_s {
                return Err(AxesError::Period {
                    first_s,
                    axis: i + 1,
                    other_s: firmware.board.period_s,
                });
            }
            firmware.mac = board.firmware.mac;
            firmware.set_axis(i as u8 + 1, n);
            board.extra.push(Axis { firmware, rig });
        }
        Ok(board)
    }

    /// Axes on this board.
    pub fn axis_count(&self) -> usize {
        1 + self.extra.len()
    }

    /// Axis `axis`'s firmware and rig (0-based; axis 0 is [`Emulator::firmware`] and
    /// [`Emulator::rig`]).
    pub fn axis(&self, axis: usize) -> Option<(&Firmware, &SimulatedRig)> {
        match axis {
            0 => Some((&self.firmware, &self.rig)),
            k => self.extra.get(k - 1).map(|a| (&a.firmware, &a.rig)),
        }
    }

    /// Axis `axis`'s firmware and rig, to act on them (a test, a fault injection).
    pub fn axis_mut(&mut self, axis: usize) -> Option<(&mut Firmware, &mut SimulatedRig)> {
        match axis {
            0 => Some((&mut self.firmware, &mut self.rig)),
            k => self
                .extra
                .get_mut(k - 1)
                .map(|a| (&mut a.firmware, &mut a.rig)),
        }
    }

    /// Whether any axis runs its law or a program.
    pub(crate) fn any_running(&self) -> bool {
        self.firmware.board.is_running() || self.extra.iter().any(|a| a.firmware.board.is_running())
    }

    /// The first latched fault over the axes, axis 0 first.
    pub fn stage_fault(&self) -> FaultCode {
        core::iter::once(&self.firmware)
            .chain(self.extra.iter().map(|a| &a.firmware))
            .map(|f| f.board.supervisor.fault())
            .find(|f| *f != FaultCode::None)
            .unwrap_or(FaultCode::None)
    }

    /// Whether any axis other than 0 has a rig still coming to rest.
    pub(crate) fn extra_rig_moving(&self) -> bool {
        self.extra.iter().any(|a| crate::rig_moving(&a.rig))
    }

    /// One period of axes 1 to 3 (after axis 0's), then the stage's supervisor. Returns the
    /// ASYNC frames they send.
    pub(crate) fn tick_extra_axes(&mut self) -> [Option<Frame>; MAX_AXES - 1] {
        let mut frames: [Option<Frame>; MAX_AXES - 1] = core::array::from_fn(|_| None);
        if self.extra.is_empty() {
            return frames;
        }
        for (k, (axis, slot)) in self.extra.iter_mut().zip(frames.iter_mut()).enumerate() {
            if axis.rig.period_s() != axis.firmware.board.period_s {
                axis.rig.set_period_s(axis.firmware.board.period_s);
            }
            axis.firmware.board.sync_period();
            crate::latch_plant_failure(&mut axis.firmware, &axis.rig, &mut self.events, k + 1);
            *slot = axis.firmware.tick(&mut axis.rig);
            axis.rig.advance();
        }
        if self.stage_fault() != FaultCode::None {
            for firmware in core::iter::once(&mut self.firmware)
                .chain(self.extra.iter_mut().map(|a| &mut a.firmware))
            {
                if firmware.board.is_running() {
                    firmware.board.stop();
                    firmware.board.set_lock(true);
                }
            }
        }
        frames
    }

    fn route(&self, request: &Frame) -> Route {
        let Ok(decoded) = Request::decode(request) else {
            return Route::First;
        };
        match decoded.axis() {
            Some(EVERY_AXIS) if matches!(decoded, Request::Start { .. }) => Route::StartAll,
            Some(0) | None
                if matches!(
                    decoded,
                    Request::SetRate { .. } | Request::SetStream { .. } | Request::Abort
                ) =>
            {
                Route::Everyone(Box::new(decoded))
            }
            Some(k) if usize::from(k) >= 1 && usize::from(k) <= self.extra.len() => {
                Route::Extra(usize::from(k) - 1)
            }
            _ => Route::First,
        }
    }

    /// The reply to `request` on a board of several axes (the module's routing); `None` when
    /// it is not for this board. Every axis's watchdog is fed.
    pub(crate) fn handle_stage(&mut self, request: &Frame) -> Option<Frame> {
        if request.mac != self.firmware.mac && request.mac != BROADCAST {
            return None;
        }
        for axis in &mut self.extra {
            axis.firmware.board.supervisor.heartbeat();
        }
        if &request.rpc == b"stat" {
            let timing = self.lateness.report();
            for axis in &mut self.extra {
                axis.firmware.timing = timing;
            }
        }
        match self.route(request) {
            Route::First => self.firmware.handle(request),
            Route::StartAll => {
                let reply = self.firmware.handle(request);
                if reply.as_ref().is_none_or(|f| &f.rpc == b"_err") {
                    return reply;
                }
                for k in 0..self.extra.len() {
                    let start = Request::Start { axis: k as u8 + 1 };
                    if let Err(error) = self.extra[k].firmware.dispatch(&start) {
                        // None starts: those already started stop before any tick ran.
                        self.firmware.board.stop();
                        for axis in &mut self.extra[..k] {
                            axis.firmware.board.stop();
                        }
                        return self.extra[k].firmware.error_frame(request, error);
                    }
                }
                reply
            }
            Route::Extra(k) => {
                self.firmware.board.supervisor.heartbeat();
                let reply = self.extra[k].firmware.handle(request);
                if self.extra[k].firmware.take_reset_request() {
                    let axis = &mut self.extra[k];
                    let _ = reset_rig_of(&mut axis.firmware, &mut axis.rig, None);
                }
                reply
            }
            Route::Everyone(decoded) => {
                if matches!(*decoded, Request::SetRate { .. })
                    && self.extra.iter().any(|a| a.firmware.board.is_running())
                {
                    self.firmware.board.supervisor.heartbeat();
                    return self.firmware.error_frame(request, WireError::Busy);
                }
                let reply = self.firmware.handle(request);
                let refused = reply.as_ref().is_some_and(|f| &f.rpc == b"_err");
                if !refused {
                    for axis in &mut self.extra {
                        let _ = axis.firmware.dispatch(&decoded);
                    }
                }
                reply
            }
        }
    }

    /// Answers one request frame as the board does (routed by its axis index on a board of
    /// several axes), then runs the homing step a `rset` asked for; `None` when the frame is
    /// not for this board. For an environment that moves the frames itself (a simulated stage
    /// in the caller's process).
    pub fn handle_request(&mut self, request: &Frame) -> Option<Frame> {
        let reply = if self.extra.is_empty() {
            self.firmware.handle(request)
        } else {
            self.handle_stage(request)
        };
        if self.firmware.take_reset_request() {
            let _ = self.reset_rig(None);
        }
        reply
    }

    /// One control period of every axis, then the stage's supervisor, with no link (the
    /// caller paces it).
    pub fn step(&mut self) {
        let _ = self.tick(None);
    }

    /// Puts axis `axis`'s rig back in its config's initial state ([`Emulator::reset_rig`]
    /// for axis 0).
    pub fn reset_axis_rig(
        &mut self,
        axis: usize,
        initial_position_m: Option<f64>,
    ) -> Result<(), ResetError> {
        match self.axis_mut(axis) {
            Some((firmware, rig)) => reset_rig_of(firmware, rig, initial_position_m),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pneubench_core::board::status;
    use pneubench_sim::{Config, Experiment};

    fn experiment(text: &str) -> Experiment {
        Experiment::from_config(&Config::from_toml_str(text, "t").unwrap(), "t").unwrap()
    }

    #[test]
    fn a_fault_stops_every_axis_in_its_period_and_locks_them_in_the_next() {
        let plain = experiment("[trajectory]\ninitial_position_mm = 20\ntarget_mm = 60\n");
        let faulty = experiment(
            "[trajectory]\ninitial_position_mm = 20\ntarget_mm = 60\n[[faults]]\nkind = \"supply_loss\"\nstart_s = 0.2\n",
        );
        let mut board = Emulator::with_axes(
            &[&plain, &plain, &plain, &faulty],
            Framing::WithDataChecksum,
            Pace::Lockstep,
        )
        .unwrap();
        assert_eq!(board.axis_count(), 4);
        for axis in 0..4u8 {
            let firmware = board.axis_mut(usize::from(axis)).unwrap().0;
            let trajectory = pneubench_protocol::WireTrajectory::Step {
                initial_um: 20_000,
                target_um: 60_000,
                start_us: 0,
            };
            firmware
                .dispatch(&Request::SetTrajectory { axis, trajectory })
                .unwrap();
            firmware.dispatch(&Request::Start { axis }).unwrap();
        }
        let mut latched = None;
        for tick in 0..2000 {
            board.tick(None);
            if board.axis(3).unwrap().0.board.has_fault() {
                latched = Some(tick);
                break;
            }
            assert!((0..4).all(|a| board.axis(a).unwrap().0.board.is_running()));
        }
        let tick = latched.expect("the fault latched");
        // In that period: every other axis stopped, its lock commanded.
        for axis in 0..3 {
            let firmware = board.axis(axis).unwrap().0;
            assert!(!firmware.board.is_running(), "axis {axis} at tick {tick}");
            assert_eq!(firmware.board.supervisor.fault(), FaultCode::None);
        }
        board.tick(None);
        for axis in 0..3 {
            let sample = board.axis(axis).unwrap().0.last_sample();
            assert!(sample.status & status::LOCKED != 0, "axis {axis}");
            assert!(sample.status & status::RUNNING == 0, "axis {axis}");
            assert_eq!(sample.commanded_pa, [0.0, 0.0], "axis {axis}: vented");
        }
        assert_eq!(board.stage_fault(), FaultCode::SupplyLoss);
    }

    #[test]
    fn five_axes_and_mixed_rates_are_refused() {
        let e = experiment("");
        let five = [&e, &e, &e, &e, &e];
        let built = Emulator::with_axes(&five, Framing::WithDataChecksum, Pace::Lockstep);
        assert_eq!(built.err(), Some(AxesError::Count(5)));
        let slow = experiment("[run]\ncontrol_rate_hz = 500\n");
        let built = Emulator::with_axes(&[&e, &slow], Framing::WithDataChecksum, Pace::Lockstep);
        assert!(matches!(
            built.err(),
            Some(AxesError::Period { axis: 1, .. })
        ));
    }
}
