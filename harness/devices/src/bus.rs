//! The I²C bus as a TWI master sees it: routes each transaction to the
//! device at the addressed 7-bit address, NACKs addresses nobody emulates,
//! and keeps each device's fault timeline ([`crate::fault`]; the device
//! base acts on it).

pub use crate::fault::Fault;
use crate::fault::Window;
use crate::fault_spec::FaultSpec;
use crate::{I2cDevice, Nanos};

/// One thing that happened on the bus, for traces and counters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BusEvent {
    /// SLA+R/W; `acked` says whether a device answered.
    Start {
        t_ns: Nanos,
        address: u8,
        read: bool,
        acked: bool,
    },
    Write {
        t_ns: Nanos,
        byte: u8,
        acked: bool,
    },
    Read {
        t_ns: Nanos,
        byte: u8,
        master_ack: bool,
    },
    Stop {
        t_ns: Nanos,
    },
}

struct Slot {
    device: Box<dyn I2cDevice>,
}

/// Why a fault could not be put on the bus.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BusFaultError {
    #[error("unknown device {0:?} in a fault (known: adxl345, itg3205, hmc5883l, bmp280, lidar_lite_v3)")]
    UnknownDevice(String),
    #[error("fault {spec}: {message}")]
    Unsupported { spec: String, message: String },
}

/// Counters kept by the bus.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BusStats {
    /// Address phases ACKed by a device.
    pub acked_starts: u64,
    /// Address phases nobody ACKed.
    pub nacked_starts: u64,
    pub bytes_written: u64,
    pub bytes_read: u64,
}

/// The bus and the devices on it.
#[derive(Default)]
pub struct Bus {
    slots: Vec<Slot>,
    /// Index of the slot addressed by the current transaction, if any ACKed.
    selected: Option<usize>,
    stats: BusStats,
    trace: Option<Vec<BusEvent>>,
}

impl std::fmt::Debug for Bus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Bus")
            .field(
                "devices",
                &self
                    .slots
                    .iter()
                    .map(|s| (s.device.name(), s.device.address(), s.device.faults()))
                    .collect::<Vec<_>>(),
            )
            .field("stats", &self.stats)
            .finish()
    }
}

impl Bus {
    pub fn new() -> Self {
        Self::default()
    }

    /// Puts a device on the bus. Two devices at one address is a wiring
    /// error the caller made; the first one keeps answering.
    pub fn attach(&mut self, device: impl I2cDevice) -> &mut Self {
        self.slots.push(Slot { device: Box::new(device) });
        self
    }

    /// Sets the fault of the device called `name` (its whole timeline: the
    /// window the shorthand stands for, or none); false if there is no such
    /// device.
    pub fn set_fault(&mut self, name: &str, fault: Fault) -> bool {
        match self.slots.iter_mut().find(|s| s.device.name() == name) {
            Some(slot) => slot.device.set_faults(fault.window().into_iter().collect()).is_ok(),
            None => false,
        }
    }

    /// Adds `window` to the timeline of the device called `device`. Errors
    /// name the device (not on the bus) or the kind (not one it has).
    pub fn add_fault(&mut self, device: &str, window: Window) -> Result<(), BusFaultError> {
        let slot = self
            .slots
            .iter_mut()
            .find(|s| s.device.name() == device)
            .ok_or_else(|| BusFaultError::UnknownDevice(device.to_string()))?;
        let mut windows = slot.device.faults().to_vec();
        windows.push(window);
        let spec = FaultSpec { device: slot.device.name(), window };
        slot.device
            .set_faults(windows)
            .map_err(|message| BusFaultError::Unsupported { spec: spec.to_string(), message })
    }

    /// Every fault on the bus, device by device, in the order added.
    pub fn faults(&self) -> Vec<FaultSpec> {
        self.slots
            .iter()
            .flat_map(|s| s.device.faults().iter().map(|w| FaultSpec { device: s.device.name(), window: *w }))
            .collect()
    }

    /// Starts recording every bus event (off by default: it grows with the run).
    pub fn enable_trace(&mut self) {
        self.trace.get_or_insert_with(Vec::new);
    }

    /// The events recorded since [`Bus::enable_trace`].
    pub fn trace(&self) -> &[BusEvent] {
        self.trace.as_deref().unwrap_or(&[])
    }

    pub fn stats(&self) -> BusStats {
        self.stats
    }

    /// The device of type `D`, if one is attached.
    pub fn device<D: I2cDevice>(&self) -> Option<&D> {
        self.slots.iter().find_map(|s| s.device.as_any().downcast_ref::<D>())
    }

    /// Mutable access to the device of type `D`.
    pub fn device_mut<D: I2cDevice>(&mut self) -> Option<&mut D> {
        self.slots.iter_mut().find_map(|s| s.device.as_any_mut().downcast_mut::<D>())
    }

    /// Name, 7-bit address and fault timeline of every attached device.
    pub fn devices(&self) -> impl Iterator<Item = (&'static str, u8, &[Window])> + '_ {
        self.slots.iter().map(|s| (s.device.name(), s.device.address(), s.device.faults()))
    }

    fn record(&mut self, event: BusEvent) {
        if let Some(trace) = &mut self.trace {
            trace.push(event);
        }
    }

    /// Whether a START with this address byte (8-bit form) loses
    /// arbitration at `now`: the addressed device has a `bus_error` window
    /// active. The simulator's TWI adapter asks before [`Bus::start`]; on
    /// true it makes the master's TWI report status 0x38 and addresses
    /// nobody (the START is recorded, NACKed, in the trace and counters).
    pub fn start_lost(&mut self, sla: u8, now: Nanos) -> bool {
        let address = sla >> 1;
        let lost = self.slots.iter().any(|s| {
            s.device.address() == address
                && s.device.faults().iter().any(|w| w.kind == crate::fault::Kind::BusError && w.active(now))
        });
        if lost {
            self.selected = None;
            self.stats.nacked_starts += 1;
            self.record(BusEvent::Start { t_ns: now, address, read: sla & 1 == 1, acked: false });
        }
        lost
    }

    /// The address byte of a START or repeated START, in the 8-bit form
    /// (R/W in bit 0). Returns whether a device ACKed.
    pub fn start(&mut self, sla: u8, now: Nanos) -> bool {
        let address = sla >> 1;
        let read = sla & 1 == 1;
        self.selected = self.slots.iter().position(|s| s.device.address() == address);
        let acked = match self.selected {
            Some(i) => self.slots[i].device.start(read, now),
            None => false,
        };
        if !acked {
            self.selected = None;
            self.stats.nacked_starts += 1;
        } else {
            self.stats.acked_starts += 1;
        }
        self.record(BusEvent::Start { t_ns: now, address, read, acked });
        acked
    }

    /// A data byte from the master. NACKed when no device is selected.
    pub fn write(&mut self, byte: u8, now: Nanos) -> bool {
        let acked = match self.selected {
            Some(i) => self.slots[i].device.write(byte, now),
            _ => false,
        };
        self.stats.bytes_written += 1;
        self.record(BusEvent::Write { t_ns: now, byte, acked });
        acked
    }

    /// A data byte read by the master. With nobody driving the bus, the
    /// pull-ups make it read 0xFF.
    pub fn read(&mut self, master_ack: bool, now: Nanos) -> u8 {
        let byte = match self.selected {
            Some(i) => self.slots[i].device.read(master_ack, now),
            _ => 0xFF,
        };
        self.stats.bytes_read += 1;
        self.record(BusEvent::Read { t_ns: now, byte, master_ack });
        byte
    }

    /// STOP condition: ends the transaction.
    pub fn stop(&mut self, now: Nanos) {
        if let Some(i) = self.selected.take() {
            self.slots[i].device.stop(now);
        }
        self.record(BusEvent::Stop { t_ns: now });
    }
}
