//! Devices on comm ports: things that are not C40s but speak the comm-port protocol, such
//! as the PC's printer-port interface card on the root (thesis §2.2.3).
//!
//! A device owns one end of a link. The scheduler runs it at the times it asks for, and
//! whenever the link brings what it waits for (a word in its input FIFO, room in its
//! output FIFO). When it runs, at cycle `now`, it reads and writes its FIFOs through a
//! [`DevicePort`], and says when it wants to run next.

use crate::commport::{Action, End, PortView, FIFO_WORDS};
use crate::interconnect::Attach;
use crate::sched::{Event, World};
use crate::time::{Cycle, NEVER};
use crate::trace::TraceEvent;

/// When a device wants to run again.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Next {
    /// Run at this cycle at the latest (NEVER: no deadline).
    pub at: Cycle,
    /// Also run as soon as the input FIFO holds a word.
    pub on_input: bool,
    /// Also run as soon as the output FIFO has room.
    pub on_output: bool,
}

impl Next {
    /// Run again only at `at`.
    pub const fn at(at: Cycle) -> Next {
        Next {
            at,
            on_input: false,
            on_output: false,
        }
    }
    /// Run when a word arrives.
    pub const fn on_input() -> Next {
        Next {
            at: NEVER,
            on_input: true,
            on_output: false,
        }
    }
    /// Never run again.
    pub const fn never() -> Next {
        Next {
            at: NEVER,
            on_input: false,
            on_output: false,
        }
    }
}

/// A device's end of its link at one cycle.
///
/// The same device runs on the timed emulator and on the functional backend; the port
/// hides which. On the functional backend there is no clock: `now` is the device's own
/// time, which moves to whatever its last [`Next`] asked for.
pub struct DevicePort<'a> {
    inner: PortInner<'a>,
    now: Cycle,
}

enum PortInner<'a> {
    Timed {
        world: &'a mut World,
        link: usize,
        end: End,
    },
    Untimed {
        link: &'a mut crate::functional::links::UntimedLink,
        end: End,
    },
}

impl<'a> DevicePort<'a> {
    pub(crate) fn untimed(
        link: &'a mut crate::functional::links::UntimedLink,
        end: End,
        now: Cycle,
    ) -> DevicePort<'a> {
        DevicePort {
            inner: PortInner::Untimed { link, end },
            now,
        }
    }
}

impl DevicePort<'_> {
    /// The cycle the device runs at.
    pub fn now(&self) -> Cycle {
        self.now
    }

    fn view(&self) -> PortView {
        match &self.inner {
            PortInner::Timed { world, link, end } => world.links[*link].link.view(*end, self.now),
            PortInner::Untimed { link, end } => link.view(*end),
        }
    }

    /// Words waiting in the device's input FIFO.
    pub fn input_words(&self) -> usize {
        self.view().input
    }

    /// Room in the device's output FIFO.
    pub fn output_room(&self) -> usize {
        FIFO_WORDS - self.view().output.min(FIFO_WORDS)
    }

    /// Takes the next input word, if there is one.
    pub fn read(&mut self) -> Option<u32> {
        let now = self.now;
        let (world, l, end) = match &mut self.inner {
            PortInner::Untimed { link, end } => return link.read(*end),
            PortInner::Timed { world, link, end } => (world, *link, *end),
        };
        let link = &mut world.links[l].link;
        if link.view(end, now).input == 0 {
            return None;
        }
        let v = link.next_input(end, now);
        link.submit(end, now, Action::Read);
        world.trace_access(|| TraceEvent::LinkAction {
            link: l,
            end,
            cycle: now,
            action: Action::Read,
        });
        v
    }

    /// Pushes a word into the output FIFO if there is room.
    pub fn write(&mut self, w: u32) -> bool {
        let now = self.now;
        let (world, l, end) = match &mut self.inner {
            PortInner::Untimed { link, end } => return link.write(*end, w),
            PortInner::Timed { world, link, end } => (world, *link, *end),
        };
        let link = &mut world.links[l].link;
        if link.view(end, now).output >= FIFO_WORDS {
            return false;
        }
        link.submit(end, now, Action::Write(w));
        world.trace_access(|| TraceEvent::LinkAction {
            link: l,
            end,
            cycle: now,
            action: Action::Write(w),
        });
        true
    }

    /// Records a trace event (e.g. a printer-port byte). The functional backend keeps
    /// no trace.
    pub fn trace(&mut self, e: TraceEvent) {
        if let PortInner::Timed { world, .. } = &mut self.inner {
            world.trace(e);
        }
    }
}

/// A device attached to a comm port.
pub trait Device: 'static {
    /// Runs the device at `port.now()`. Returns when to run next.
    fn run(&mut self, port: &mut DevicePort<'_>) -> Next;

    /// Called once when the run ends (flush output, finish files).
    fn finish(&mut self, _now: Cycle) {}

    /// Lets the owner downcast the device after the run.
    fn as_any(&mut self) -> &mut dyn std::any::Any;
}

/// A device and its scheduling state.
pub(crate) struct DeviceSlot {
    pub device: Option<Box<dyn Device>>,
    pub link: usize,
    pub end: End,
    pub next: Next,
    /// Distinguishes scheduled runs, so stale ones are ignored.
    pub token: u64,
    /// When the device last ran.
    pub last: Cycle,
}

impl World {
    /// Attaches a device to a new link whose other end is `peer`; the device is end
    /// `end` of that link. Returns the device's index.
    pub(crate) fn add_device(
        &mut self,
        device: Box<dyn Device>,
        peer: Attach,
        device_end: End,
    ) -> usize {
        let id = self.devices.len();
        let timing = self.link_timing;
        let (a, b) = match device_end {
            End::A => (Attach::Device(id), peer),
            End::B => (peer, Attach::Device(id)),
        };
        let link = self.add_link(timing, a, b);
        self.devices.push(DeviceSlot {
            device: Some(device),
            link,
            end: device_end,
            next: Next::at(0),
            token: 0,
            last: 0,
        });
        self.schedule_device(id);
        id
    }

    /// Pushes the device's next run as an event.
    pub(crate) fn schedule_device(&mut self, d: usize) {
        self.next_token += 1;
        let token = self.next_token;
        let slot = &mut self.devices[d];
        slot.token = token;
        let mut at = slot.next.at;
        let link = &self.links[slot.link].link;
        if slot.next.on_input {
            if let Some(t) = link.input_ready_at(slot.end) {
                at = at.min(t);
            }
        }
        if slot.next.on_output {
            if let Some(t) = link.output_room_at(slot.end) {
                at = at.min(t);
            }
        }
        if at != NEVER {
            let at = at.max(slot.last);
            self.events.push(at, Event::DeviceRun { device: d, token });
        }
    }

    /// A DeviceRun event: run the device if the event is current.
    pub(crate) fn run_device(&mut self, d: usize, token: u64, now: Cycle) {
        if self.devices[d].token != token {
            return;
        }
        let Some(mut dev) = self.devices[d].device.take() else {
            return;
        };
        let (link, end) = (self.devices[d].link, self.devices[d].end);
        // The device acts at `now`: everything before it must be processed first, and
        // nothing from `now` on (its own actions come at `now`).
        self.settle_link_for(link, None, Some((d, now)));
        let next = {
            let mut port = DevicePort {
                inner: PortInner::Timed {
                    world: self,
                    link,
                    end,
                },
                now,
            };
            dev.run(&mut port)
        };
        self.devices[d].device = Some(dev);
        self.devices[d].next = next;
        self.devices[d].last = now;
        self.after_link_change(link);
        self.schedule_device(d);
    }

    /// After link `l` changed: re-schedule a device on it that waits for a word or room.
    pub(crate) fn wake_devices_on(&mut self, l: usize) {
        for end in [End::A, End::B] {
            if let Attach::Device(d) = self.links[l].ends[end.index()] {
                let n = self.devices[d].next;
                if n.on_input || n.on_output {
                    self.schedule_device(d);
                }
            }
        }
    }
}
