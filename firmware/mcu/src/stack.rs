//! Stack depth by painting: at reset the free stack is filled with a pattern; the deepest
//! word that no longer holds it marks the most stack ever used.

const PAINT: u32 = 0x5AC3_5AC3;
/// Words left unpainted below the stack pointer at the time of painting.
const GUARD_WORDS: usize = 16;

unsafe extern "C" {
    /// First byte after the statics (cortex-m-rt).
    static __sheap: u32;
    /// Start of .data: the first byte of RAM (cortex-m-rt).
    static __sdata: u32;
    /// Top of the stack (cortex-m-rt).
    static _stack_start: u32;
}

fn bottom() -> usize {
    core::ptr::addr_of!(__sheap) as usize
}

/// The top of the stack.
pub fn top() -> usize {
    core::ptr::addr_of!(_stack_start) as usize
}

/// Bytes of statics (.data, .bss, .uninit).
pub fn static_bytes() -> usize {
    bottom() - core::ptr::addr_of!(__sdata) as usize
}

/// Bytes of RAM between the statics and the top: the stack's room.
pub fn size_bytes() -> usize {
    top() - bottom()
}

/// Paints the free stack below the current stack pointer.
pub fn paint() {
    let sp = cortex_m::register::msp::read() as usize;
    let mut word = bottom();
    while word + 4 * GUARD_WORDS < sp {
        // SAFETY: [bottom, sp) is RAM no one uses: above the statics, below the live stack.
        unsafe { core::ptr::write_volatile(word as *mut u32, PAINT) };
        word += 4;
    }
}

/// The deepest stack use since [`paint`], bytes.
pub fn used_bytes() -> usize {
    let mut word = bottom();
    // SAFETY: reads of RAM words between the statics and the top of the stack.
    while word < top() && unsafe { core::ptr::read_volatile(word as *const u32) } == PAINT {
        word += 4;
    }
    top() - word
}
