//! Drivers for what QEMU's mps2-an386 models (Arm's AN386 for the MPS2 board: a Cortex-M4 with
//! the CMSDK APB peripherals): two UARTs, a timer and the FPGA's LED register, the board's one
//! general-purpose output, which drives the lock valve's solenoid.
//!
//! Addresses and layouts are those of the AN386 application note (CMSDK APB UART, timer) and
//! QEMU's `hw/arm/mps2.c`; the APB clock is 25 MHz.

use core::ptr::{read_volatile, write_volatile};

/// The APB (and core) clock, Hz.
pub const CLOCK_HZ: u32 = 25_000_000;

fn read(address: usize) -> u32 {
    // SAFETY: every address passed is a 32-bit register of a peripheral of the AN386 map,
    // which reads without side effects other than the peripheral's own.
    unsafe { read_volatile(address as *const u32) }
}

fn write(address: usize, value: u32) {
    // SAFETY: as for `read`; these registers take any 32-bit value.
    unsafe { write_volatile(address as *mut u32, value) }
}

/// A CMSDK APB UART: one-byte receive and transmit buffers.
#[derive(Debug)]
pub struct Uart {
    base: usize,
}

const UART_DATA: usize = 0x00;
const UART_STATE: usize = 0x04;
const UART_CTRL: usize = 0x08;
const UART_INTCLEAR: usize = 0x0C;
const UART_BAUDDIV: usize = 0x10;
/// CTRL: transmit and receive enabled, receive interrupt enabled.
const CTRL_TX_RX_RXINT: u32 = 0b1011;
const INT_RX: u32 = 1 << 1;
const STATE_TX_FULL: u32 = 1 << 0;
const STATE_RX_FULL: u32 = 1 << 1;

impl Uart {
    /// UART0 (0x4000_4000): the Bowler link to the host.
    pub const UART0: usize = 0x4000_4000;
    /// UART1 (0x4000_5000): the processor-in-the-loop link to the plant.
    pub const UART1: usize = 0x4000_5000;

    /// Enables the UART at `base` (one of [`Uart::UART0`], [`Uart::UART1`]) at 25 MHz / 16,
    /// with its receive interrupt (which only wakes the processor: see [`Uart::clear_rx_interrupt`]).
    pub fn new(base: usize) -> Self {
        write(base + UART_BAUDDIV, 16);
        write(base + UART_CTRL, CTRL_TX_RX_RXINT);
        Self { base }
    }

    /// Whether a byte is waiting.
    pub fn has_byte(&self) -> bool {
        read(self.base + UART_STATE) & STATE_RX_FULL != 0
    }

    /// Clears the receive interrupt of the UART at `base` (the byte stays in the buffer).
    pub fn clear_rx_interrupt(base: usize) {
        write(base + UART_INTCLEAR, INT_RX);
    }

    /// The byte received, if one is waiting.
    pub fn try_read(&mut self) -> Option<u8> {
        (read(self.base + UART_STATE) & STATE_RX_FULL != 0)
            .then(|| read(self.base + UART_DATA) as u8)
    }

    /// Sends bytes, waiting while the transmit buffer is full.
    pub fn write_all(&mut self, bytes: &[u8]) {
        for &b in bytes {
            while read(self.base + UART_STATE) & STATE_TX_FULL != 0 {}
            write(self.base + UART_DATA, u32::from(b));
        }
    }
}

/// The UARTs' receive interrupts on the AN386 (UART0 RX is IRQ 0, UART1 RX is IRQ 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RxInterrupt {
    /// UART0 receive.
    Uart0 = 0,
    /// UART1 receive.
    Uart1 = 2,
}

// SAFETY: the numbers are those of the AN386's interrupt map, all below its 32 lines.
unsafe impl cortex_m::interrupt::InterruptNumber for RxInterrupt {
    fn number(self) -> u16 {
        self as u16
    }
}

/// CMSDK APB timer 1 (0x4000_1000), free running from 2^32 - 1 down at the APB clock: the
/// counter the tick's cost is measured with.
#[derive(Debug)]
pub struct CostTimer;

const TIMER1: usize = 0x4000_1000;
const TIMER_CTRL: usize = 0x00;
const TIMER_VALUE: usize = 0x04;
const TIMER_RELOAD: usize = 0x08;

impl CostTimer {
    /// Starts the counter.
    pub fn start() -> Self {
        write(TIMER1 + TIMER_RELOAD, u32::MAX);
        write(TIMER1 + TIMER_VALUE, u32::MAX);
        write(TIMER1 + TIMER_CTRL, 1);
        Self
    }

    /// The counter (counts down).
    pub fn now(&self) -> u32 {
        read(TIMER1 + TIMER_VALUE)
    }

    /// Counts from `earlier` (a [`CostTimer::now`]) to now.
    pub fn since(&self, earlier: u32) -> u32 {
        earlier.wrapping_sub(self.now())
    }
}

/// The lock valve's output: LED0 of the FPGA I/O block (0x4002_8000), bit 0.
#[derive(Debug)]
pub struct LockPin;

const FPGAIO_LED0: usize = 0x4002_8000;

impl LockPin {
    /// Drives the pin (true: lock engaged).
    pub fn set(&mut self, engaged: bool) {
        let leds = read(FPGAIO_LED0);
        write(FPGAIO_LED0, (leds & !1) | u32::from(engaged));
    }

    /// The pin as read back from the register.
    pub fn is_set(&self) -> bool {
        read(FPGAIO_LED0) & 1 != 0
    }
}
